"""Unit conversions used at the edges of the harness (DESIGN.md "Units and conventions").

Everything inside the packages is SI (m, kg, s, rad, J, N m). Years, days, hours and degrees
appear only in scenario files, on the command line and in printed summaries, and are
converted with these constants and nowhere else (``x_s = x_days * DAY_S``, ``x_deg = x_rad / DEG``).
"""

import math

#: Julian year [s] (DESIGN.md: ``YEAR_S = 365.25*86400``).
YEAR_S = 365.25 * 86400.0
#: Day [s].
DAY_S = 86400.0
#: Hour [s].
HOUR_S = 3600.0
#: Degree [rad].
DEG = math.pi / 180.0
