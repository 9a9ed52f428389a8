//! `lifecycle_msgs` (Jazzy 2.0.3) as CDR structs in field order: the messages of
//! `~/transition_event` and the four lifecycle services' requests and replies
//! (`msg/standard/lifecycle_msgs/`, copied from the Jazzy wheels). An empty request is rosidl's
//! one-byte `structure_needs_at_least_one_member`.

use crate::lifecycle::{self, Step};
use serde::{Deserialize, Serialize};

/// lifecycle_msgs/State.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct State {
    pub id: u8,
    pub label: String,
}

/// lifecycle_msgs/Transition.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Transition {
    pub id: u8,
    pub label: String,
}

/// lifecycle_msgs/TransitionDescription.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionDescription {
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}

/// lifecycle_msgs/TransitionEvent.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionEvent {
    /// ns (the node's clock).
    pub timestamp: u64,
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}

/// An empty service request (rosidl gives it one byte).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EmptyRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// lifecycle_msgs/srv/ChangeState request.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChangeStateRequest {
    pub transition: Transition,
}

/// lifecycle_msgs/srv/ChangeState response.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChangeStateResponse {
    pub success: bool,
}

/// lifecycle_msgs/srv/GetState response.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetStateResponse {
    pub current_state: State,
}

/// lifecycle_msgs/srv/GetAvailableStates response.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetAvailableStatesResponse {
    pub available_states: Vec<State>,
}

/// lifecycle_msgs/srv/GetAvailableTransitions response.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetAvailableTransitionsResponse {
    pub available_transitions: Vec<TransitionDescription>,
}

impl From<lifecycle::State> for State {
    fn from(s: lifecycle::State) -> Self {
        State { id: s.id(), label: s.label().into() }
    }
}

impl From<lifecycle::Transition> for Transition {
    fn from(t: lifecycle::Transition) -> Self {
        Transition { id: t.id(), label: t.label().into() }
    }
}

impl From<lifecycle::Transition> for TransitionDescription {
    fn from(t: lifecycle::Transition) -> Self {
        TransitionDescription { transition: t.into(), start_state: t.start().into(), goal_state: t.goal().into() }
    }
}

impl TransitionEvent {
    /// One step of the machine at `timestamp_ns`. rcl_lifecycle fills only the two states (its
    /// transition and timestamp stay zero); the transition taken and the time are given here too.
    pub fn of(step: &Step, timestamp_ns: u64) -> Self {
        TransitionEvent {
            timestamp: timestamp_ns,
            transition: step.transition.into(),
            start_state: step.start.into(),
            goal_state: step.goal.into(),
        }
    }
}

/// `~/get_available_states`: every state, as rcl_lifecycle registers them.
pub fn available_states() -> GetAvailableStatesResponse {
    GetAvailableStatesResponse { available_states: lifecycle::State::ALL.iter().map(|s| (*s).into()).collect() }
}

/// `~/get_available_transitions` in `state`: its transitions with start and goal (rclcpp's answer).
pub fn available_transitions(state: lifecycle::State) -> GetAvailableTransitionsResponse {
    GetAvailableTransitionsResponse { available_transitions: lifecycle::available_transitions(state).map(Into::into).collect() }
}

/// `~/get_transition_graph`: every transition of the machine.
pub fn transition_graph() -> GetAvailableTransitionsResponse {
    GetAvailableTransitionsResponse { available_transitions: lifecycle::all_transitions().map(Into::into).collect() }
}

/// The services' `.srv` texts (request `---` response), as Jazzy installs them.
pub const SERVICE_DEFINITIONS: &[(&str, &str)] = &[
    ("lifecycle_msgs/srv/ChangeState", include_str!("../../msg/standard/lifecycle_msgs/srv/ChangeState.srv")),
    ("lifecycle_msgs/srv/GetState", include_str!("../../msg/standard/lifecycle_msgs/srv/GetState.srv")),
    ("lifecycle_msgs/srv/GetAvailableStates", include_str!("../../msg/standard/lifecycle_msgs/srv/GetAvailableStates.srv")),
    ("lifecycle_msgs/srv/GetAvailableTransitions", include_str!("../../msg/standard/lifecycle_msgs/srv/GetAvailableTransitions.srv")),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::types::{definition, fields, full_definition, RosMessage};

    /// Field names of a struct in serialisation order (serde's order is the CDR layout).
    fn names<T: Serialize>(v: &T) -> Vec<String> {
        match serde_yaml_ng::to_value(v).unwrap() {
            serde_yaml_ng::Value::Mapping(m) => m.keys().map(|k| k.as_str().unwrap().to_string()).collect(),
            other => panic!("not a struct: {other:?}"),
        }
    }

    fn def_names(text: &str) -> Vec<String> {
        fields(text, "lifecycle_msgs").into_iter().map(|f| f.name).collect()
    }

    #[test]
    fn the_structs_follow_the_jazzy_definitions_field_by_field() {
        for (ty, got) in [
            ("lifecycle_msgs/msg/State", names(&State::default())),
            ("lifecycle_msgs/msg/Transition", names(&Transition::default())),
            ("lifecycle_msgs/msg/TransitionDescription", names(&TransitionDescription::default())),
            ("lifecycle_msgs/msg/TransitionEvent", names(&TransitionEvent::default())),
        ] {
            assert_eq!(got, def_names(definition(ty).unwrap()), "{ty}");
        }
        let f = fields(definition("lifecycle_msgs/msg/TransitionEvent").unwrap(), "lifecycle_msgs");
        assert_eq!(f[0].type_name, "uint64");
        assert_eq!(f[3].type_name, "lifecycle_msgs/State");
        assert!(full_definition(TransitionEvent::TYPE_NAME).unwrap().contains("MSG: lifecycle_msgs/Transition\n"));
        let srv = |n: &str| {
            let text = SERVICE_DEFINITIONS.iter().find(|(k, _)| k.ends_with(n)).unwrap().1;
            let (q, a) = text.split_once("---").unwrap();
            (def_names(q), def_names(a))
        };
        let empty = vec!["structure_needs_at_least_one_member".to_string()];
        let or_empty = |v: Vec<String>| if v.is_empty() { empty.clone() } else { v };
        assert_eq!(srv("ChangeState"), (names(&ChangeStateRequest::default()), names(&ChangeStateResponse::default())));
        for (n, a) in [
            ("/GetState", names(&GetStateResponse::default())),
            ("/GetAvailableStates", names(&GetAvailableStatesResponse::default())),
            ("/GetAvailableTransitions", names(&GetAvailableTransitionsResponse::default())),
        ] {
            let (q, want_a) = srv(n);
            assert_eq!((or_empty(q), want_a), (names(&EmptyRequest::default()), a), "{n}");
        }
    }

    /// The CDR of a reply as rmw serialises it: a State is its id byte, then the label (u32
    /// length with the NUL, bytes, NUL).
    #[cfg(feature = "bag")]
    #[test]
    fn a_get_state_reply_encodes_as_rmw_does() {
        let r = GetStateResponse { current_state: lifecycle::State::Active.into() };
        let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&r).unwrap();
        assert_eq!(bytes, [3, 0, 0, 0, 7, 0, 0, 0, b'a', b'c', b't', b'i', b'v', b'e', 0]);
    }

    #[test]
    fn the_answers_are_rclcpps() {
        let s = available_states();
        assert_eq!(s.available_states.len(), 11);
        assert_eq!(s.available_states[3], State { id: 3, label: "active".into() });
        let t = available_transitions(lifecycle::State::Inactive);
        let got: Vec<_> =
            t.available_transitions.iter().map(|d| (d.transition.id, d.start_state.id, d.goal_state.label.as_str())).collect();
        assert_eq!(got, [(2, 2, "cleaningup"), (3, 2, "activating"), (6, 2, "shuttingdown")]);
        let step = Step {
            transition: lifecycle::Transition::OnConfigureSuccess,
            start: lifecycle::State::Configuring,
            goal: lifecycle::State::Inactive,
        };
        let e = TransitionEvent::of(&step, 7);
        assert_eq!(
            (e.timestamp, e.transition.id, e.transition.label.as_str(), e.start_state.id, e.goal_state.id),
            (7, 10, "transition_success", 10, 2)
        );
    }
}
