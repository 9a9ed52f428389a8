//! What rcl_lifecycle gives a managed node: the services `~/change_state`, `~/get_state`,
//! `~/get_available_states`, `~/get_available_transitions` and `~/get_transition_graph`
//! (`lifecycle_msgs/srv/*`) and the `~/transition_event` publisher, made for both RMWs' clients
//! as the parameter services are (one server per mapping, [`param_services::server`]). The state
//! machine is [`crate::lifecycle`]; the node answers with [`crate::wire::lifecycle`]'s messages.

use super::context;
use super::param_services::{self, server};
use crate::ros::RosError;
use crate::wire::lifecycle::*;
use ros2_client::dds::{Node, Publisher, Server, ServiceMapping};
use ros2_client::qos::{Durability, History, Reliability};
use ros2_client::QosProfile;

/// The topic of the transition events, before remapping.
pub const TRANSITION_EVENT: &str = "~/transition_event";

// requests and replies of ros2-client's servers
impl ros2_client::Message for ChangeStateRequest {}
impl ros2_client::Message for ChangeStateResponse {}
impl ros2_client::Message for EmptyRequest {}
impl ros2_client::Message for GetStateResponse {}
impl ros2_client::Message for GetAvailableStatesResponse {}
impl ros2_client::Message for GetAvailableTransitionsResponse {}

/// One mapping's lifecycle services.
pub struct LifecycleServers {
    pub change_state: Server<ChangeStateRequest, ChangeStateResponse>,
    pub get_state: Server<EmptyRequest, GetStateResponse>,
    pub get_available_states: Server<EmptyRequest, GetAvailableStatesResponse>,
    pub get_available_transitions: Server<EmptyRequest, GetAvailableTransitionsResponse>,
    /// Every transition of the machine (what `ros2 lifecycle list --all` reads).
    pub get_transition_graph: Server<EmptyRequest, GetAvailableTransitionsResponse>,
}

impl LifecycleServers {
    /// The services under the node's fully qualified name, in `mapping`.
    pub fn create(node: &mut Node, fqn: &str, mapping: ServiceMapping) -> Result<Self, RosError> {
        const L: &str = "lifecycle_msgs";
        Ok(LifecycleServers {
            change_state: server(node, fqn, mapping, "change_state", (L, "ChangeState"))?,
            get_state: server(node, fqn, mapping, "get_state", (L, "GetState"))?,
            get_available_states: server(node, fqn, mapping, "get_available_states", (L, "GetAvailableStates"))?,
            get_available_transitions: server(node, fqn, mapping, "get_available_transitions", (L, "GetAvailableTransitions"))?,
            get_transition_graph: server(node, fqn, mapping, "get_transition_graph", (L, "GetAvailableTransitions"))?,
        })
    }
}

/// rcl_lifecycle's transition-event QoS (rmw_qos_profile_default): reliable, volatile, keep-last 10.
fn transition_event_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable { when_full: ros2_client::qos::WhenFull::Wait(std::time::Duration::from_millis(100)) })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// What a managed node has: the services for both mappings and the event publisher.
pub struct Lifecycle {
    pub servers: [LifecycleServers; 2],
    pub events: Publisher<TransitionEvent>,
}

impl Lifecycle {
    pub fn open(node: &mut Node, args: &super::args::RosArgs, name: &str, fqn: &str) -> Result<Self, RosError> {
        let servers = [
            LifecycleServers::create(node, fqn, param_services::MAPPINGS[0])?,
            LifecycleServers::create(node, fqn, param_services::MAPPINGS[1])?,
        ];
        let events_topic = context::topic_name(args, name, fqn, TRANSITION_EVENT);
        let q = transition_event_qos();
        let t = context::topic(node, &events_topic, ("lifecycle_msgs", "TransitionEvent"), &q)?;
        let events = node.create_publisher(&t, Some(q)).map_err(|e| RosError::Dds(format!("publisher {events_topic}: {e}")))?;
        Ok(Lifecycle { servers, events })
    }
}
