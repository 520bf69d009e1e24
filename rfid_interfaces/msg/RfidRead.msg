# One read of the reader: did the target answer at one transmit intensity with the antenna
# at one angle. A scan is one pass over every (angle, intensity) pair; its reads share scan_id.
# Units and frames follow REP 103.

uint8 STATUS_OK=0
# The read could not be made (device lost, timeout, power refused). Not a "not found".
uint8 STATUS_FAILED=1

# stamp: when the read was made; frame_id: the robot's base frame.
std_msgs/Header header
uint32 scan_id
# Position of this read in its scan (0-based) and number of reads per scan.
uint16 index
uint16 count
# Relative transmit intensity (dB), the paper's I_r: 3, 6, 9 or 12 by default.
float32 intensity_db
# Antenna angle in the base frame (rad, 0 ahead, counter-clockwise positive).
float32 angle
uint8 status
bool found
# EPC of the answering tag (hex, upper case); empty when not found.
string epc
# Received signal strength (dBm); NaN when unknown.
float32 rssi
# Why a read failed; empty when status is STATUS_OK.
string error
