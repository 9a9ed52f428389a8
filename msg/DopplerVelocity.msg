# Doppler ground-speed and drift-angle meter (DISS) sample, body frame.
std_msgs/Header header
float64 ground_speed              # m/s
float64 drift_angle               # rad, track minus body heading, (-pi, pi]
float64 ground_speed_variance     # (m/s)^2
float64 drift_angle_variance      # rad^2
