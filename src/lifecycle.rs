//! The managed-node state machine of REP-2006, exactly as rcl_lifecycle's default state machine
//! (what rclcpp_lifecycle and rclpy's LifecycleNode run): the primary and transition states with
//! `lifecycle_msgs/msg/State`'s ids and labels, the transitions with `lifecycle_msgs/msg/Transition`'s
//! ids and labels, a request by id or label (the label, when given, wins: rclcpp's
//! `on_change_state`), and the callback outcomes success / failure / error that pick the next
//! state. Pure: the node (`ros::nav_node`) supplies the callbacks and publishes the events.

/// A state, by its `lifecycle_msgs/msg/State` id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    Unknown = 0,
    Unconfigured = 1,
    Inactive = 2,
    Active = 3,
    Finalized = 4,
    Configuring = 10,
    CleaningUp = 11,
    ShuttingDown = 12,
    Activating = 13,
    Deactivating = 14,
    ErrorProcessing = 15,
}

impl State {
    /// Every state in the order rcl_lifecycle registers them (what `~/get_available_states`
    /// lists): unknown, the primary states, the transition states.
    pub const ALL: [State; 11] = [
        State::Unknown,
        State::Unconfigured,
        State::Inactive,
        State::Active,
        State::Finalized,
        State::Configuring,
        State::CleaningUp,
        State::ShuttingDown,
        State::Activating,
        State::Deactivating,
        State::ErrorProcessing,
    ];

    pub fn id(self) -> u8 {
        self as u8
    }

    /// rcl_lifecycle's label.
    pub fn label(self) -> &'static str {
        match self {
            State::Unknown => "unknown",
            State::Unconfigured => "unconfigured",
            State::Inactive => "inactive",
            State::Active => "active",
            State::Finalized => "finalized",
            State::Configuring => "configuring",
            State::CleaningUp => "cleaningup",
            State::ShuttingDown => "shuttingdown",
            State::Activating => "activating",
            State::Deactivating => "deactivating",
            State::ErrorProcessing => "errorprocessing",
        }
    }

    /// A primary state (a request can only be made in one of these).
    pub fn is_primary(self) -> bool {
        matches!(self, State::Unconfigured | State::Inactive | State::Active | State::Finalized)
    }
}

/// A transition, by its `lifecycle_msgs/msg/Transition` id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Transition {
    Configure = 1,
    Cleanup = 2,
    Activate = 3,
    Deactivate = 4,
    UnconfiguredShutdown = 5,
    InactiveShutdown = 6,
    ActiveShutdown = 7,
    OnConfigureSuccess = 10,
    OnConfigureFailure = 11,
    OnConfigureError = 12,
    OnCleanupSuccess = 20,
    OnCleanupFailure = 21,
    OnCleanupError = 22,
    OnActivateSuccess = 30,
    OnActivateFailure = 31,
    OnActivateError = 32,
    OnDeactivateSuccess = 40,
    OnDeactivateFailure = 41,
    OnDeactivateError = 42,
    OnShutdownSuccess = 50,
    OnShutdownFailure = 51,
    OnShutdownError = 52,
    OnErrorSuccess = 60,
    OnErrorFailure = 61,
    OnErrorError = 62,
}

use State as S;
use Transition as T;

/// Every transition as rcl_lifecycle registers it: (transition, start, goal), in its order (the
/// order `~/get_available_transitions` lists a state's transitions in).
const TABLE: [(Transition, State, State); 25] = [
    (T::Configure, S::Unconfigured, S::Configuring),
    (T::OnConfigureSuccess, S::Configuring, S::Inactive),
    (T::OnConfigureFailure, S::Configuring, S::Unconfigured),
    (T::OnConfigureError, S::Configuring, S::ErrorProcessing),
    (T::Cleanup, S::Inactive, S::CleaningUp),
    (T::OnCleanupSuccess, S::CleaningUp, S::Unconfigured),
    (T::OnCleanupFailure, S::CleaningUp, S::Inactive),
    (T::OnCleanupError, S::CleaningUp, S::ErrorProcessing),
    (T::Activate, S::Inactive, S::Activating),
    (T::OnActivateSuccess, S::Activating, S::Active),
    (T::OnActivateFailure, S::Activating, S::Inactive),
    (T::OnActivateError, S::Activating, S::ErrorProcessing),
    (T::Deactivate, S::Active, S::Deactivating),
    (T::OnDeactivateSuccess, S::Deactivating, S::Inactive),
    (T::OnDeactivateFailure, S::Deactivating, S::Active),
    (T::OnDeactivateError, S::Deactivating, S::ErrorProcessing),
    (T::UnconfiguredShutdown, S::Unconfigured, S::ShuttingDown),
    (T::InactiveShutdown, S::Inactive, S::ShuttingDown),
    (T::ActiveShutdown, S::Active, S::ShuttingDown),
    (T::OnShutdownSuccess, S::ShuttingDown, S::Finalized),
    (T::OnShutdownFailure, S::ShuttingDown, S::Finalized),
    (T::OnShutdownError, S::ShuttingDown, S::ErrorProcessing),
    (T::OnErrorSuccess, S::ErrorProcessing, S::Unconfigured),
    (T::OnErrorFailure, S::ErrorProcessing, S::Finalized),
    (T::OnErrorError, S::ErrorProcessing, S::Finalized),
];

impl Transition {
    pub fn id(self) -> u8 {
        self as u8
    }

    /// rcl_lifecycle's label: the three shutdowns are all `shutdown`, the private ones
    /// `transition_success` / `transition_failure` / `transition_error`.
    pub fn label(self) -> &'static str {
        match self {
            T::Configure => "configure",
            T::Cleanup => "cleanup",
            T::Activate => "activate",
            T::Deactivate => "deactivate",
            T::UnconfiguredShutdown | T::InactiveShutdown | T::ActiveShutdown => "shutdown",
            _ => match self.id() % 10 {
                0 => "transition_success",
                1 => "transition_failure",
                _ => "transition_error",
            },
        }
    }

    fn row(self) -> (Transition, State, State) {
        // every variant has exactly one row (a unit test checks it)
        TABLE.iter().copied().find(|(t, _, _)| *t == self).unwrap_or((self, S::Unknown, S::Unknown))
    }

    pub fn start(self) -> State {
        self.row().1
    }

    pub fn goal(self) -> State {
        self.row().2
    }
}

/// What a transition's callback reports (rclcpp's `CallbackReturn`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CallbackReturn {
    /// Done: the transition goes to its goal.
    Success,
    /// Refused, nothing broken: back to the start state (`configure` back to unconfigured).
    Failure,
    /// Something broke: to errorprocessing, whose callback decides (success → unconfigured,
    /// otherwise finalized).
    Error,
}

/// The transitions that can be taken from `state`, in rcl_lifecycle's order.
pub fn available_transitions(state: State) -> impl Iterator<Item = Transition> {
    TABLE.iter().filter(move |(_, s, _)| *s == state).map(|(t, _, _)| *t)
}

/// Every transition of the machine, in rcl_lifecycle's order (`~/get_transition_graph`).
pub fn all_transitions() -> impl Iterator<Item = Transition> {
    TABLE.iter().map(|(t, _, _)| *t)
}

/// One step the machine took: what `~/transition_event` says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    pub transition: Transition,
    pub start: State,
    pub goal: State,
}

/// Why a request was not started (the state is unchanged; `~/change_state` answers false).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    #[error("no transition labelled `{label}` from {}", .state.label())]
    Label { label: String, state: State },
    #[error("no transition {id} from {}", .state.label())]
    Id { id: u8, state: State },
}

/// The outcome of a change: the steps taken (each one `~/transition_event`) and whether the
/// callback succeeded (what `~/change_state` answers).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Change {
    pub steps: Vec<Step>,
    pub success: bool,
}

/// The state machine: the current state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Machine {
    state: State,
}

impl Default for Machine {
    fn default() -> Self {
        Machine { state: S::Unconfigured }
    }
}

impl Machine {
    pub fn state(&self) -> State {
        self.state
    }

    /// The transition a `~/change_state` request names from the current state: by `label` when
    /// it is not empty (rclcpp: the label wins, since `ros2 service call` leaves the id 0),
    /// else by `id`. Only the current state's transitions are found, so a private one (10–62)
    /// is never requestable.
    pub fn lookup(&self, id: u8, label: &str) -> Result<Transition, Refused> {
        let mut from_here = available_transitions(self.state);
        if !label.is_empty() {
            from_here.find(|t| t.label() == label).ok_or(Refused::Label { label: label.to_string(), state: self.state })
        } else {
            from_here.find(|t| t.id() == id).ok_or(Refused::Id { id, state: self.state })
        }
    }

    fn take(&mut self, t: Transition, steps: &mut Vec<Step>) {
        let step = Step { transition: t, start: t.start(), goal: t.goal() };
        self.state = step.goal;
        steps.push(step);
    }

    /// The private transition out of transition state `s` for callback outcome `r`.
    fn outcome_of(s: State, r: CallbackReturn) -> Option<Transition> {
        let i = match r {
            CallbackReturn::Success => 0,
            CallbackReturn::Failure => 1,
            CallbackReturn::Error => 2,
        };
        available_transitions(s).nth(i)
    }

    /// Run `t` (from [`Machine::lookup`]): into its transition state, `callback` of that state,
    /// out by the callback's outcome; on error, `callback(ErrorProcessing)` and out of it
    /// (rclcpp's `change_state`). `callback` gets the transition state it runs in and the
    /// primary state the change started from.
    pub fn change(&mut self, t: Transition, mut callback: impl FnMut(State, State) -> CallbackReturn) -> Result<Change, Refused> {
        if t.start() != self.state {
            return Err(Refused::Id { id: t.id(), state: self.state });
        }
        let from = self.state;
        let mut steps = Vec::with_capacity(3);
        self.take(t, &mut steps);
        let r = callback(self.state, from);
        if let Some(out) = Self::outcome_of(self.state, r) {
            self.take(out, &mut steps);
        }
        if self.state == S::ErrorProcessing {
            let e = callback(S::ErrorProcessing, from);
            if let Some(out) = Self::outcome_of(S::ErrorProcessing, e) {
                self.take(out, &mut steps);
            }
        }
        Ok(Change { steps, success: r == CallbackReturn::Success })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use CallbackReturn::*;

    const PUBLIC: [Transition; 7] =
        [T::Configure, T::Cleanup, T::Activate, T::Deactivate, T::UnconfiguredShutdown, T::InactiveShutdown, T::ActiveShutdown];

    fn at(state: State) -> Machine {
        Machine { state }
    }

    /// What rcl_lifecycle offers from each primary state (`ros2 lifecycle list`), with the goals
    /// being the transition states.
    #[test]
    fn each_primary_state_offers_rcl_lifecycles_transitions_in_its_order() {
        let offered = |s| available_transitions(s).map(|t| (t.id(), t.label(), t.goal().label())).collect::<Vec<_>>();
        assert_eq!(offered(S::Unconfigured), [(1, "configure", "configuring"), (5, "shutdown", "shuttingdown")]);
        assert_eq!(offered(S::Inactive), [(2, "cleanup", "cleaningup"), (3, "activate", "activating"), (6, "shutdown", "shuttingdown")]);
        assert_eq!(offered(S::Active), [(4, "deactivate", "deactivating"), (7, "shutdown", "shuttingdown")]);
        assert_eq!(offered(S::Finalized), []);
        assert_eq!(offered(S::Unknown), []);
        // each transition state offers exactly success, failure, error
        for s in [S::Configuring, S::CleaningUp, S::ShuttingDown, S::Activating, S::Deactivating, S::ErrorProcessing] {
            let labels: Vec<_> = available_transitions(s).map(|t| t.label()).collect();
            assert_eq!(labels, ["transition_success", "transition_failure", "transition_error"], "{s:?}");
        }
    }

    #[test]
    fn ids_and_labels_are_lifecycle_msgs() {
        let ids: Vec<u8> = State::ALL.iter().map(|s| s.id()).collect();
        assert_eq!(ids, [0, 1, 2, 3, 4, 10, 11, 12, 13, 14, 15]);
        let labels: Vec<_> = State::ALL.iter().map(|s| s.label()).collect();
        assert_eq!(
            labels,
            [
                "unknown",
                "unconfigured",
                "inactive",
                "active",
                "finalized",
                "configuring",
                "cleaningup",
                "shuttingdown",
                "activating",
                "deactivating",
                "errorprocessing"
            ]
        );
        assert_eq!(State::ALL.iter().filter(|s| s.is_primary()).count(), 4);
        // every transition has one row, and the rows are distinct
        for (i, (t, start, goal)) in TABLE.iter().enumerate() {
            assert_eq!((t.start(), t.goal()), (*start, *goal));
            assert!(TABLE[..i].iter().all(|(u, _, _)| u != t), "{t:?} twice");
        }
        assert_eq!(T::OnErrorError.label(), "transition_error");
        assert_eq!(T::OnShutdownFailure.label(), "transition_failure");
    }

    /// Every public transition from every primary state: valid exactly where rcl_lifecycle has
    /// it, by id and by label; an invalid one leaves the state as it was.
    #[test]
    fn every_request_from_every_primary_state_is_valid_exactly_where_rcl_has_it() {
        let valid = |s: State, t: Transition| TABLE.iter().any(|(u, a, _)| *u == t && *a == s);
        for s in [S::Unconfigured, S::Inactive, S::Active, S::Finalized] {
            for t in PUBLIC {
                let m = at(s);
                assert_eq!(m.lookup(t.id(), "").is_ok(), valid(s, t), "{s:?} {t:?} by id");
                let mut m2 = at(s);
                let by_label = m2.lookup(0, t.label());
                match by_label {
                    Ok(found) => {
                        assert_eq!(found.start(), s);
                        assert_eq!(found.label(), t.label());
                        // `shutdown` finds this state's own shutdown
                        assert!(valid(s, found));
                    }
                    Err(_) => assert!(PUBLIC.iter().all(|u| u.label() != t.label() || !valid(s, *u)), "{s:?} {}", t.label()),
                }
                if !valid(s, t) {
                    assert!(m2.change(t, |_, _| Success).is_err());
                    assert_eq!(m2.state(), s, "a refused request changes nothing");
                }
            }
            // private ids, `create` (0), `destroy` (8) and unknown labels are never requestable
            for id in [0, 8, 9, 10, 11, 12, 20, 30, 40, 50, 60, 62, 99, 255] {
                assert!(at(s).lookup(id, "").is_err(), "{s:?} id {id}");
            }
            for label in ["transition_success", "create", "destroy", "Configure", "unconfigured_shutdown"] {
                assert!(at(s).lookup(1, label).is_err(), "{s:?} {label}: the label wins over a valid id");
            }
        }
        assert_eq!(at(S::Active).lookup(0, "shutdown"), Ok(T::ActiveShutdown));
        assert_eq!(at(S::Inactive).lookup(0, "shutdown"), Ok(T::InactiveShutdown));
        assert_eq!(at(S::Unconfigured).lookup(0, "shutdown"), Ok(T::UnconfiguredShutdown));
        // the label wins over an id that would be valid
        assert_eq!(at(S::Inactive).lookup(T::Cleanup.id(), "activate"), Ok(T::Activate));
        let e = at(S::Unconfigured).lookup(0, "activate").unwrap_err();
        assert_eq!(e.to_string(), "no transition labelled `activate` from unconfigured");
        assert_eq!(at(S::Finalized).lookup(1, "").unwrap_err().to_string(), "no transition 1 from finalized");
    }

    fn run(s: State, t: Transition, r: CallbackReturn, on_error: CallbackReturn) -> (Change, State, Vec<(State, State)>) {
        let mut m = at(s);
        let mut called = Vec::new();
        let c = m
            .change(t, |now, from| {
                called.push((now, from));
                if now == S::ErrorProcessing {
                    on_error
                } else {
                    r
                }
            })
            .unwrap();
        (c, m.state(), called)
    }

    fn path(c: &Change) -> Vec<(u8, u8, u8)> {
        c.steps.iter().map(|s| (s.transition.id(), s.start.id(), s.goal.id())).collect()
    }

    /// Every valid transition with every callback outcome (and every errorprocessing outcome):
    /// the states passed through, the events, the answer.
    #[test]
    fn each_callback_outcome_leads_where_rclcpp_leads_it() {
        // (request, start, transition state, goal on success, on failure)
        let cases = [
            (T::Configure, S::Unconfigured, S::Configuring, S::Inactive, S::Unconfigured),
            (T::Cleanup, S::Inactive, S::CleaningUp, S::Unconfigured, S::Inactive),
            (T::Activate, S::Inactive, S::Activating, S::Active, S::Inactive),
            (T::Deactivate, S::Active, S::Deactivating, S::Inactive, S::Active),
            (T::UnconfiguredShutdown, S::Unconfigured, S::ShuttingDown, S::Finalized, S::Finalized),
            (T::InactiveShutdown, S::Inactive, S::ShuttingDown, S::Finalized, S::Finalized),
            (T::ActiveShutdown, S::Active, S::ShuttingDown, S::Finalized, S::Finalized),
        ];
        for (t, start, during, ok, failed) in cases {
            let (c, end, called) = run(start, t, Success, Success);
            assert!(c.success);
            assert_eq!(end, ok, "{t:?}");
            assert_eq!(called, [(during, start)]);
            assert_eq!(c.steps.len(), 2);
            assert_eq!(c.steps[0], Step { transition: t, start, goal: during });
            assert_eq!((c.steps[1].start, c.steps[1].goal, c.steps[1].transition.label()), (during, ok, "transition_success"));

            let (c, end, _) = run(start, t, Failure, Success);
            assert!(!c.success);
            assert_eq!(end, failed, "{t:?} failing");
            assert_eq!(c.steps[1].transition.label(), "transition_failure");

            // an error: errorprocessing, whose callback decides
            for (on_error, after) in [(Success, S::Unconfigured), (Failure, S::Finalized), (Error, S::Finalized)] {
                let (c, end, called) = run(start, t, Error, on_error);
                assert!(!c.success);
                assert_eq!(end, after, "{t:?} error, on_error {on_error:?}");
                assert_eq!(called, [(during, start), (S::ErrorProcessing, start)]);
                assert_eq!(c.steps.len(), 3);
                assert_eq!((c.steps[1].start, c.steps[1].goal), (during, S::ErrorProcessing));
                assert_eq!((c.steps[2].start, c.steps[2].goal), (S::ErrorProcessing, after));
            }
        }
        // the ids of a configure that errs and recovers: 1, 12, 60
        let (c, _, _) = run(S::Unconfigured, T::Configure, Error, Success);
        assert_eq!(path(&c), [(1, 1, 10), (12, 10, 15), (60, 15, 1)]);
    }

    #[test]
    fn the_lifecycle_of_a_node_driven_as_the_rclpy_test_drives_it() {
        let mut m = Machine::default();
        assert_eq!(m.state(), S::Unconfigured);
        for (label, want) in [
            ("configure", S::Inactive),
            ("activate", S::Active),
            ("deactivate", S::Inactive),
            ("activate", S::Active),
            ("deactivate", S::Inactive),
            ("cleanup", S::Unconfigured),
            ("shutdown", S::Finalized),
        ] {
            let t = m.lookup(0, label).unwrap();
            assert!(m.change(t, |_, _| Success).unwrap().success);
            assert_eq!(m.state(), want, "{label}");
        }
        assert!(available_transitions(m.state()).next().is_none(), "finalized is final");
    }
}
