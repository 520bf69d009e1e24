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
# Relative transmit intensity (dB), the paper's I_r (3, 6, 9 or 12); the default plan has 8
# levels, -9.04 to 12 dB.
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

# --- What a reader reports about a read beyond found/rssi (absent: see `reported`). ---
# Bits of `reported`: which of the fields below this read carries. A publisher that predates
# them leaves `reported` 0, so a reader of the message never takes a 0 for a measurement.
uint16 REPORTED_ANTENNA_PORT=1
uint16 REPORTED_TX_POWER=2
uint16 REPORTED_PHASE=4
uint16 REPORTED_CHANNEL=8
uint16 REPORTED_FREQUENCY=16
uint16 REPORTED_DOPPLER=32
uint16 REPORTED_READER_STAMP=64
uint16 reported
# Antenna port the read was made on (numbered from 1, as LLRP does); 0 when unknown.
uint16 antenna_port
# Transmit power of the read (dBm, at the reader's port); NaN when unknown.
float32 tx_power_dbm
# Backscatter phase of the tag's answer (rad, in [0, 2 pi)); NaN when unknown or not found.
float32 phase
# Channel the answer was heard on (the reader's hop-table index, from 1); 0 when unknown.
uint16 channel
# Carrier frequency of that channel (Hz); NaN when unknown.
float64 frequency_hz
# Doppler shift of the answer (Hz, positive: the tag approaches); NaN when unknown.
float32 doppler_hz
# When the reader first saw the tag in this read, its clock mapped to this node's ROS time;
# zero when unknown (header.stamp is when the read was published).
builtin_interfaces/Time reader_stamp
