"""Unit conversions at the edges. Internally everything is SI (rad, rad/s, N m, kg m^2, s)."""

import math

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


def rpm_from_rad_s(x):
    return x * RPM_PER_RAD_S


def rad_s_from_rpm(x):
    return x / RPM_PER_RAD_S
