# The estimated INS errors after an update, with the estimator's own statistics.
std_msgs/Header header
string estimator            # kalman | adaptive | jazwinski | bank
string mode                 # ins_only | gnss | diss | gnss_diss | autonomous
string source               # the aid of this update: gnss_velocity | diss | gnss_fix | precession
string[] state_names        # dvx dvy alpha beta psi ex ey ez dlat dlon diss_k (diss_k: DISS scale-factor error)
float64[] values            # SI, in state_names order
float64[] std_devs
float64[] innovations       # z - H x, SI
float64[] innovation_std_devs
float64 nis                 # normalised innovation squared
bool accepted               # fused
bool gated                  # rejected by the source's chi-square gate (the state is the prediction)
float64 q_hat               # Jazwinski process-noise scale (NaN if none)
uint32 window               # innovation window in use (0 if none)
float64 overload            # GNSS-derived load factor behind the window (NaN if none)
float64[] observability     # per-state live observability degree 0..1 (state_names order; empty when off)
bool[] frozen               # states left out of this update (freeze_below_degree; all false when off)
string mode_reason          # why the node is in this mode (e.g. "no external velocity for 2.0 s; precession angles fresh")
float64 mode_time_s         # time in this mode at this update, s
string bridging             # outage forecaster: "gmdh: …" per velocity component (dvx dvy) its rows, basis families and held-out regularity, or why prediction alone; "predict: …" when off
float64 bridging_model_age_s  # age of the forecaster's model in force (stamp − its newest history sample), s; NaN without one
float64[] bridging_regularity # held-out regularity Δ²(B) of that model per component dvx dvy (1 = no better than prediction alone; NaN where none); position follows as their integral
