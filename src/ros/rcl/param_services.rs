//! The six `rcl_interfaces` parameter services of a node (`~/list_parameters`, `~/get_parameters`,
//! `~/get_parameter_types`, `~/set_parameters`, `~/set_parameters_atomically`,
//! `~/describe_parameters`), so `ros2 param` and rclpy's parameter client reach the node.
//!
//! Why our own and not ros2-client's: its built-in services are fixed to the "Enhanced" request/
//! reply mapping (rmw_fastrtps_cpp's), and they own the parameter store, while a set here must go
//! through the node's validation and rebuild the estimator.
//!
//! Both RMWs' clients at once: rmw_fastrtps_cpp correlates a reply by the related-sample-identity
//! inline QoS ("Enhanced"), rmw_cyclonedds_cpp by a 16-byte header (client id, sequence) in front
//! of the payload. Each service has one server per mapping on the same topics, so every request
//! reaches both; it decodes in its own mapping only (the other reads 16 bytes too many or too few
//! and fails), and a reply is correlated by the client of that mapping only. [`server`] makes
//! every service of the node so (the lifecycle services too: [`super::lifecycle`]).

use crate::ros::RosError;
use crate::wire::msg::{TriggerRequest, TriggerResponse};
use ros2_client::dds::{Node, Server, ServiceMapping};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::rcl_interfaces::*;
use ros2_client::{Name, QosProfile, ServiceTypeName};
use std::time::Duration;

/// The mappings served: rmw_fastrtps_cpp's and rmw_cyclonedds_cpp's.
pub const MAPPINGS: [ServiceMapping; 2] = [ServiceMapping::Enhanced, ServiceMapping::Cyclone];

/// The RMW a mapping belongs to, for the log and /diagnostics.
pub fn mapping_name(m: ServiceMapping) -> &'static str {
    match m {
        ServiceMapping::Enhanced => "rmw_fastrtps_cpp",
        ServiceMapping::Cyclone => "rmw_cyclonedds_cpp",
        ServiceMapping::Basic => "basic",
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

impl ros2_client::Message for TriggerRequest {}
impl ros2_client::Message for TriggerResponse {}

/// `~/<service>` of type std_srvs/srv/Trigger, one server per mapping of [`MAPPINGS`] (the node's
/// `~/reset`), with the parameter services' QoS.
pub fn trigger_servers(node: &mut Node, fqn: &str, service: &str) -> Result<[Server<TriggerRequest, TriggerResponse>; 2], RosError> {
    let name = Name::new(fqn, service).map_err(|e| RosError::Name(format!("{fqn}/{service}: {e}")))?;
    let one = |node: &mut Node, m: ServiceMapping| {
        node.create_server(m, &name, &ServiceTypeName::new("std_srvs", "Trigger"), service_qos(), service_qos())
            .map_err(|e| RosError::Dds(format!("service {fqn}/{service}: {e}")))
    };
    Ok([one(node, MAPPINGS[0])?, one(node, MAPPINGS[1])?])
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

/// One server of `~/<service>` (type `<pkg>/srv/<ty>`) under the node `fqn` in `mapping`, with
/// the services' QoS; errors name the service. Every service of the node is made by this.
pub fn server<Q, A>(
    node: &mut Node,
    fqn: &str,
    mapping: ServiceMapping,
    service: &str,
    (pkg, ty): (&str, &str),
) -> Result<Server<Q, A>, RosError>
where
    Q: ros2_client::Message + Clone + 'static,
    A: ros2_client::Message + 'static,
{
    let q = service_qos();
    let n = Name::new(fqn, service).map_err(|e| RosError::Name(format!("{fqn}/{service}: {e}")))?;
    node.create_server(mapping, &n, &ServiceTypeName::new(pkg, ty), q.clone(), q)
        .map_err(|e| RosError::Dds(format!("service {fqn}/{service}: {e}")))
}

impl ParamServers {
    /// The six services under the node's fully qualified name.
    pub fn create(node: &mut Node, fqn: &str, mapping: ServiceMapping) -> Result<Self, RosError> {
        const R: &str = "rcl_interfaces";
        Ok(ParamServers {
            mapping,
            list: server(node, fqn, mapping, "list_parameters", (R, "ListParameters"))?,
            get: server(node, fqn, mapping, "get_parameters", (R, "GetParameters"))?,
            get_types: server(node, fqn, mapping, "get_parameter_types", (R, "GetParameterTypes"))?,
            set: server(node, fqn, mapping, "set_parameters", (R, "SetParameters"))?,
            set_atomically: server(node, fqn, mapping, "set_parameters_atomically", (R, "SetParametersAtomically"))?,
            describe: server(node, fqn, mapping, "describe_parameters", (R, "DescribeParameters"))?,
        })
    }
}
