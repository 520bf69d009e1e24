# Where the localizer believes the tag is, from one scan (and, with fusion, the scans before).
# Units and frames follow REP 103.

# stamp: end of the scan; frame_id: the robot's base frame at the scan.
std_msgs/Header header
# When the scan's first read was made: the robot stood still from here to header.stamp.
builtin_interfaces/Time scan_start
uint32 scan_id
# False: the tag answered nothing (range, bearing and position are then meaningless).
bool found
# Range (m) and bearing (rad, 0 ahead, CCW positive) of the tag in the base frame.
float64 range
float64 bearing
float64 range_stddev
float64 bearing_stddev
# The tag is at least this far (m) with probability 1 - the localizer's lower_quantile, whatever
# the belief's shape: a straight drive of range_lower - c stays c clear of it. NaN: no bound.
float64 range_lower
# The same point in Cartesian form (m, base frame; z = 0).
geometry_msgs/Point position
# The scan's found bits, intensity-major ascending, angles ascending (right to left).
bool[] code
# Index of the polar-grid cell the code decoded to; -1 for none.
int32 cell
# False when the code is one the model never produces (a miss or false read was assumed).
bool exact
# Estimation method: grid, ml or fused.
string method
# What the localizer has learnt of the reader: the ratio of its real read ranges to the model's
# (1: as modelled) and that ratio's stddev. NaN when the method does not estimate it.
float64 range_scale
float64 range_scale_stddev
