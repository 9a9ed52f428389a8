//! The six `rcl_interfaces` parameter services of a node (`~/list_parameters`, `~/get_parameters`,
//! `~/get_parameter_types`, `~/set_parameters`, `~/set_parameters_atomically`,
//! `~/describe_parameters`), so `ros2 param` and rclpy's parameter client reach the node.
//!
//! Why our own and not ros2-client's: its built-in services are fixed to the "Enhanced" request/
//! reply mapping (rmw_fastrtps_cpp's), and they own the parameter store, while a set here must go
//! through the node's validation and rebuild the estimator. The mapping on the wire is the RMW's:
//! rmw_fastrtps_cpp correlates a reply by the related-sample-identity inline QoS, rmw_cyclonedds_cpp
//! by a 16-byte header (client id, sequence) in front of the payload. A request in one mapping
//! does not decode in the other, so the node speaks the one `RMW_IMPLEMENTATION` names, as every
//! ROS 2 process does (default: rmw_fastrtps_cpp, Jazzy's default RMW).

use super::RosError;
use ros2_client::dds::{Node, Server, ServiceMapping};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::rcl_interfaces::*;
use ros2_client::{Name, QosProfile, ServiceTypeName};
use std::time::Duration;

/// Which request/reply mapping `RMW_IMPLEMENTATION` means.
pub fn service_mapping(get: impl Fn(&str) -> Option<String>) -> Result<ServiceMapping, RosError> {
    match get("RMW_IMPLEMENTATION").as_deref().map(str::trim) {
        None | Some("") | Some("rmw_fastrtps_cpp") | Some("rmw_fastrtps_dynamic_cpp") => Ok(ServiceMapping::Enhanced),
        Some("rmw_cyclonedds_cpp") => Ok(ServiceMapping::Cyclone),
        // rmw_connextdds: the "basic" RPC mapping unless told "extended" (untested here: no Connext)
        Some("rmw_connextdds") => Ok(match get("RMW_CONNEXT_REQUEST_REPLY_MAPPING").as_deref().map(str::trim) {
            Some("extended") => ServiceMapping::Enhanced,
            _ => ServiceMapping::Basic,
        }),
        Some(other) => Err(RosError::Env {
            var: "RMW_IMPLEMENTATION",
            why: format!("`{other}`: the node's services speak rmw_fastrtps_cpp (the default), rmw_cyclonedds_cpp or rmw_connextdds"),
        }),
    }
}

/// The RMW a mapping belongs to, for the log.
pub fn mapping_name(m: ServiceMapping) -> &'static str {
    match m {
        ServiceMapping::Enhanced => "rmw_fastrtps_cpp",
        ServiceMapping::Cyclone => "rmw_cyclonedds_cpp",
        ServiceMapping::Basic => "rmw_connextdds (basic)",
    }
}

/// rmw_qos_profile_services_default: reliable, volatile, keep-last 10.
fn service_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::Wait(Duration::from_millis(100)) })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// rmw_qos_profile_parameter_events: reliable, volatile, keep-last 1000.
pub fn parameter_events_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::Wait(Duration::from_millis(100)) })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1000 })
}

pub struct ParamServers {
    pub mapping: ServiceMapping,
    pub list: Server<ListParametersRequest, ListParametersResponse>,
    pub get: Server<GetParametersRequest, GetParametersResponse>,
    pub get_types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    pub set: Server<SetParametersRequest, SetParametersResponse>,
    pub set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
    pub describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
}

impl ParamServers {
    /// The six services under the node's fully qualified name.
    pub fn create(node: &mut Node, fqn: &str, mapping: ServiceMapping) -> Result<Self, RosError> {
        let q = service_qos();
        let name = |s: &str| Name::new(fqn, s).map_err(|e| RosError::Name(format!("{fqn}/{s}: {e}")));
        let ty = |s: &str| ServiceTypeName::new("rcl_interfaces", s);
        let dds = |s: &str, e: ros2_client::CreateError| RosError::Dds(format!("service {fqn}/{s}: {e}"));
        Ok(ParamServers {
            mapping,
            list: node
                .create_server(mapping, &name("list_parameters")?, &ty("ListParameters"), q.clone(), q.clone())
                .map_err(|e| dds("list_parameters", e))?,
            get: node
                .create_server(mapping, &name("get_parameters")?, &ty("GetParameters"), q.clone(), q.clone())
                .map_err(|e| dds("get_parameters", e))?,
            get_types: node
                .create_server(mapping, &name("get_parameter_types")?, &ty("GetParameterTypes"), q.clone(), q.clone())
                .map_err(|e| dds("get_parameter_types", e))?,
            set: node
                .create_server(mapping, &name("set_parameters")?, &ty("SetParameters"), q.clone(), q.clone())
                .map_err(|e| dds("set_parameters", e))?,
            set_atomically: node
                .create_server(mapping, &name("set_parameters_atomically")?, &ty("SetParametersAtomically"), q.clone(), q.clone())
                .map_err(|e| dds("set_parameters_atomically", e))?,
            describe: node
                .create_server(mapping, &name("describe_parameters")?, &ty("DescribeParameters"), q.clone(), q)
                .map_err(|e| dds("describe_parameters", e))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue12_the_mapping_follows_rmw_implementation() {
        let m = |v: Option<&str>| service_mapping(|_| v.map(str::to_string));
        assert_eq!(m(None).unwrap(), ServiceMapping::Enhanced);
        assert_eq!(m(Some("rmw_fastrtps_cpp")).unwrap(), ServiceMapping::Enhanced);
        assert_eq!(m(Some(" rmw_cyclonedds_cpp ")).unwrap(), ServiceMapping::Cyclone);
        assert_eq!(m(Some("rmw_connextdds")).unwrap(), ServiceMapping::Basic);
        let e = m(Some("rmw_zenoh_cpp")).unwrap_err().to_string();
        assert!(e.contains("RMW_IMPLEMENTATION") && e.contains("rmw_zenoh_cpp"), "{e}");
    }
}
