"""Standard ROS 2 Jazzy message definitions used by nav_correction, embedded as .msg text.

Why embedded: the harness must work on a machine with no ROS 2 install, and the wire format of a
message is fixed by its field list (order, types, array bounds). Field lists and constants are the
Jazzy ones (common_interfaces 5.3, rcl_interfaces 2.0); comments are shortened. Note that Jazzy's
sensor_msgs/NavSatStatus has no STATUS_UNKNOWN (added after Jazzy); its wire format is the same.
"""

DEFINITIONS = {
    "builtin_interfaces/Time": """
# Time indicates a specific point in time, relative to a clock's 0 point.
int32 sec          # seconds component, valid over all int32 values
uint32 nanosec     # nanoseconds component, [0, 10e9)
""",
    "builtin_interfaces/Duration": """
int32 sec
uint32 nanosec
""",
    "std_msgs/Header": """
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id
""",
    "std_msgs/String": """
string data
""",
    "geometry_msgs/Vector3": """
float64 x
float64 y
float64 z
""",
    "geometry_msgs/Point": """
float64 x
float64 y
float64 z
""",
    "geometry_msgs/Quaternion": """
float64 x 0
float64 y 0
float64 z 0
float64 w 1
""",
    "geometry_msgs/Pose": """
Point position
Quaternion orientation
""",
    "geometry_msgs/PoseWithCovariance": """
Pose pose
# Row-major 6x6 covariance; parameters (x, y, z, rotation about X, Y, Z)
float64[36] covariance
""",
    "geometry_msgs/Twist": """
Vector3  linear
Vector3  angular
""",
    "geometry_msgs/TwistWithCovariance": """
Twist twist
float64[36] covariance
""",
    "geometry_msgs/TwistWithCovarianceStamped": """
std_msgs/Header header
TwistWithCovariance twist
""",
    "geometry_msgs/TwistStamped": """
std_msgs/Header header
Twist twist
""",
    "nav_msgs/Odometry": """
std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
""",
    "sensor_msgs/NavSatStatus": """
int8 STATUS_NO_FIX =  -1        # unable to fix position
int8 STATUS_FIX =      0        # unaugmented fix
int8 STATUS_SBAS_FIX = 1        # with satellite-based augmentation
int8 STATUS_GBAS_FIX = 2        # with ground-based augmentation

int8 status

uint16 SERVICE_GPS =     1
uint16 SERVICE_GLONASS = 2
uint16 SERVICE_COMPASS = 4      # includes BeiDou.
uint16 SERVICE_GALILEO = 8

uint16 service
""",
    "sensor_msgs/NavSatFix": """
std_msgs/Header header
NavSatStatus status
float64 latitude
float64 longitude
float64 altitude
float64[9] position_covariance

uint8 COVARIANCE_TYPE_UNKNOWN = 0
uint8 COVARIANCE_TYPE_APPROXIMATED = 1
uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2
uint8 COVARIANCE_TYPE_KNOWN = 3

uint8 position_covariance_type
""",
    "diagnostic_msgs/KeyValue": """
string key
string value
""",
    "diagnostic_msgs/DiagnosticStatus": """
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3

byte level
string name
string message
string hardware_id
KeyValue[] values
""",
    "diagnostic_msgs/DiagnosticArray": """
std_msgs/Header header
DiagnosticStatus[] status
""",
    "rosgraph_msgs/Clock": """
builtin_interfaces/Time clock
""",
    "rcl_interfaces/Log": """
byte DEBUG=10
byte INFO=20
byte WARN=30
byte ERROR=40
byte FATAL=50

builtin_interfaces/Time stamp
uint8 level
string name
string msg
string file
string function
uint32 line
""",
    # the parameter messages (rcl_interfaces 2.0.3, Jazzy)
    "rcl_interfaces/ParameterType": """
uint8 PARAMETER_NOT_SET=0
uint8 PARAMETER_BOOL=1
uint8 PARAMETER_INTEGER=2
uint8 PARAMETER_DOUBLE=3
uint8 PARAMETER_STRING=4
uint8 PARAMETER_BYTE_ARRAY=5
uint8 PARAMETER_BOOL_ARRAY=6
uint8 PARAMETER_INTEGER_ARRAY=7
uint8 PARAMETER_DOUBLE_ARRAY=8
uint8 PARAMETER_STRING_ARRAY=9
""",
    "rcl_interfaces/ParameterValue": """
uint8 type
bool bool_value
int64 integer_value
float64 double_value
string string_value
byte[] byte_array_value
bool[] bool_array_value
int64[] integer_array_value
float64[] double_array_value
string[] string_array_value
""",
    "rcl_interfaces/Parameter": """
string name
ParameterValue value
""",
    "rcl_interfaces/FloatingPointRange": """
float64 from_value
float64 to_value
float64 step
""",
    "rcl_interfaces/IntegerRange": """
int64 from_value
int64 to_value
uint64 step
""",
    "rcl_interfaces/ParameterDescriptor": """
string name
uint8 type
string description
string additional_constraints
bool read_only false
bool dynamic_typing false
FloatingPointRange[<=1] floating_point_range
IntegerRange[<=1] integer_range
""",
    "rcl_interfaces/SetParametersResult": """
bool successful
string reason
""",
    "rcl_interfaces/ListParametersResult": """
string[] names
string[] prefixes
""",
    "rcl_interfaces/ParameterEvent": """
builtin_interfaces/Time stamp
string node
Parameter[] new_parameters
Parameter[] changed_parameters
Parameter[] deleted_parameters
""",
}

# Services: (request, response) field lists of rcl_interfaces' parameter services (Jazzy).
SERVICES = {
    "rcl_interfaces/ListParameters": ("""
uint64 DEPTH_RECURSIVE=0
string[] prefixes
uint64 depth
""", """
ListParametersResult result
"""),
    "rcl_interfaces/GetParameters": ("""
string[] names
""", """
ParameterValue[] values
"""),
    "rcl_interfaces/GetParameterTypes": ("""
string[] names
""", """
uint8[] types
"""),
    "rcl_interfaces/SetParameters": ("""
Parameter[] parameters
""", """
SetParametersResult[] results
"""),
    "rcl_interfaces/SetParametersAtomically": ("""
Parameter[] parameters
""", """
SetParametersResult result
"""),
    "rcl_interfaces/DescribeParameters": ("""
string[] names
""", """
ParameterDescriptor[] descriptors
"""),
}
