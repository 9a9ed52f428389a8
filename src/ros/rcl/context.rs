//! The DDS participant: domain from `ROS_DOMAIN_ID` (ros2-client does not read it), discovery
//! pinned to loopback unless the environment widens it, topics by their remapped names, and a stderr logger
//! for RustDDS's `log` output (without one its warnings vanish).

use crate::ros::RosError;
use ros2_client::{Context, QosProfile};
use std::net::{IpAddr, Ipv4Addr};

/// How far discovery reaches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// 127.0.0.1 only (the default).
    Localhost,
    /// Every interface (`ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`).
    Subnet,
}

/// Read the discovery range the way ROS 2 Jazzy does, but default to loopback: nothing here
/// leaves the machine unless the user says so with `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`
/// (`ROS_LOCALHOST_ONLY=1` also means loopback; `OFF` and `SYSTEM_DEFAULT` are treated as
/// loopback).
pub fn discovery_range(get: impl Fn(&str) -> Option<String>) -> Result<DiscoveryRange, RosError> {
    match get("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref().map(str::trim) {
        None | Some("") | Some("LOCALHOST") | Some("OFF") | Some("SYSTEM_DEFAULT") => Ok(DiscoveryRange::Localhost),
        Some("SUBNET") => {
            if get("ROS_LOCALHOST_ONLY").as_deref() == Some("1") {
                Ok(DiscoveryRange::Localhost)
            } else {
                Ok(DiscoveryRange::Subnet)
            }
        }
        Some(other) => Err(RosError::Env {
            var: "ROS_AUTOMATIC_DISCOVERY_RANGE",
            why: format!("`{other}`: expected LOCALHOST, SUBNET, OFF or SYSTEM_DEFAULT"),
        }),
    }
}

/// `ROS_DOMAIN_ID` (0–232 as in ROS 2; empty or unset = 0).
pub fn domain_id(get: impl Fn(&str) -> Option<String>) -> Result<u16, RosError> {
    match get("ROS_DOMAIN_ID").as_deref().map(str::trim) {
        None | Some("") => Ok(0),
        Some(s) => match s.parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(RosError::Env { var: "ROS_DOMAIN_ID", why: format!("`{s}`: expected an integer 0–232") }),
        },
    }
}

fn env(k: &str) -> Option<String> {
    std::env::var(k).ok()
}

/// A ros2-client context on the environment's domain, loopback-pinned by default.
pub fn make_context() -> Result<(Context, u16, DiscoveryRange), RosError> {
    let domain = domain_id(env)?;
    let range = discovery_range(env)?;
    let mut b = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain);
    if range == DiscoveryRange::Localhost {
        b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    // RustDDS's threads inherit the mask of the thread that builds the participant: with SIGINT and
    // SIGTERM blocked there, a signal never lands on them (mio returns EINTR without retrying and
    // RustDDS then ends that thread's loop: DDS I/O would stop silently, or teardown would hang)
    let dp =
        with_termination_signals_blocked(|| b.build()).map_err(|e| RosError::Dds(format!("domain participant (domain {domain}): {e}")))?;
    let ctx = Context::from_domain_participant(dp).map_err(|e| RosError::Dds(format!("context: {e}")))?;
    Ok((ctx, domain, range))
}

/// The node `namespace`/`name` on `ctx`, with /rosout as `args` say.
pub fn new_node(
    ctx: &Context,
    args: &crate::ros::rcl::args::RosArgs,
    namespace: &str,
    name: &str,
) -> Result<ros2_client::dds::Node, RosError> {
    let node_name = ros2_client::NodeName::new(namespace, name).map_err(|e| RosError::Name(format!("{namespace}/{name}: {e}")))?;
    ctx.new_node(node_name, ros2_client::NodeOptions::new().enable_rosout(args.rosout)).map_err(|e| RosError::Dds(format!("node: {e}")))
}

/// The final name of the topic `default` (`/abs`, `rel` or `~/x`) after the node's remaps.
pub fn topic_name(args: &crate::ros::rcl::args::RosArgs, node_name: &str, fqn: &str, default: &str) -> String {
    args.remap(node_name, fqn, &crate::params::file::resolve(fqn, default))
}

/// The DDS topic `name`, typed `pkg/msg/ty`, with QoS `q`.
pub fn topic(
    node: &ros2_client::dds::Node,
    name: &str,
    (pkg, ty): (&str, &str),
    q: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
    let parsed = ros2_client::Name::parse(name).map_err(|e| RosError::Name(format!("topic {name}: {e}")))?;
    node.create_topic(&parsed, ros2_client::MessageTypeName::new(pkg, ty), q).map_err(|e| RosError::Dds(format!("topic {name}: {e}")))
}

/// Set once the node has published everything and its endpoints are being dropped.
static TEARING_DOWN: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// From here on RustDDS's records are dropped (below debug): its endpoint drops after its event
/// loop has stopped log one "Cannot remove Reader/Writer GUID … Disconnected" error each, ~30 per
/// node, which is teardown noise, not a fault.
pub fn begin_teardown() {
    TEARING_DOWN.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// stderr logger: ours at `level`; RustDDS/ros2-client at error only (their warnings on loopback
/// are per-datagram chatter such as "Message size = …"), or at `level` when it is debug.
struct StderrLogger {
    level: log::LevelFilter,
    node: String,
}

impl log::Log for StderrLogger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        let ours = m.target().starts_with("nav_correction") || m.target().starts_with("platform_sim");
        if ours {
            m.level() <= self.level
        } else {
            m.level() <= if self.level >= log::LevelFilter::Debug { self.level } else { log::LevelFilter::Error }
        }
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            // RustDDS reports leaving multicast groups that a loopback-only (or namespaced) setup
            // never had; it is shutdown noise, not a fault
            let ours = r.target().starts_with("nav_correction") || r.target().starts_with("platform_sim");
            if !ours && r.args().to_string().starts_with("leave_multicast_group") {
                return;
            }
            if !ours && self.level < log::LevelFilter::Debug && TEARING_DOWN.load(std::sync::atomic::Ordering::Relaxed) {
                return;
            }
            let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
            eprintln!("[{}] [{:.6}] [{}]: {}", r.level(), t.as_secs_f64(), self.node, r.args());
        }
    }
    fn flush(&self) {}
}

/// Install the stderr logger once (later calls are ignored).
pub fn init_logging(node: &str, level: log::LevelFilter, stdout_logs: bool) {
    let level = if stdout_logs { level } else { log::LevelFilter::Off };
    if log::set_boxed_logger(Box::new(StderrLogger { level, node: node.to_string() })).is_ok() {
        log::set_max_level(level.max(log::LevelFilter::Warn));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn envmap<'a>(kv: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| kv.iter().find(|(a, _)| *a == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn loopback_unless_widened() {
        assert_eq!(discovery_range(envmap(&[])).unwrap(), DiscoveryRange::Localhost);
        assert_eq!(discovery_range(envmap(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")])).unwrap(), DiscoveryRange::Subnet);
        assert_eq!(
            discovery_range(envmap(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"), ("ROS_LOCALHOST_ONLY", "1")])).unwrap(),
            DiscoveryRange::Localhost
        );
        assert!(discovery_range(envmap(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "everywhere")])).is_err());
    }

    #[test]
    fn domain_id_is_read_and_checked() {
        assert_eq!(domain_id(envmap(&[])).unwrap(), 0);
        assert_eq!(domain_id(envmap(&[("ROS_DOMAIN_ID", "42")])).unwrap(), 42);
        assert!(domain_id(envmap(&[("ROS_DOMAIN_ID", "233")])).is_err());
        assert!(domain_id(envmap(&[("ROS_DOMAIN_ID", "x")])).is_err());
    }
}

/// Run `f` with SIGINT and SIGTERM blocked on this thread (threads it spawns inherit the mask).
fn with_termination_signals_blocked<T>(f: impl FnOnce() -> T) -> T {
    // SAFETY: POSIX signal-set calls on stack values owned here; the old mask is restored.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old);
        let r = f();
        // a signal that arrived meanwhile is delivered now, to this thread
        libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
        r
    }
}
