# Simulator truth (platform_sim): the true navigation and the true INS errors at one instant.
std_msgs/Header header
float64 latitude            # rad
float64 longitude           # rad
float64 altitude            # m
geometry_msgs/Vector3 velocity         # ENU, m/s
float64 roll                # rad
float64 pitch               # rad
float64 yaw                 # rad, from east, counter-clockwise
float64 load_factor         # |a - g|/g
string[] error_names        # dvx dvy alpha beta psi dlat dlon drift_x drift_y drift_z accel_err_x accel_err_y
float64[] errors            # true INS errors (INS minus truth), SI, in error_names order
