//! The node's parameter server: a change is validated with the whole configuration and applied
//! all or none (reconfiguring the running pipeline), announced on `/parameter_events`, and
//! answered on `~/parameter_result` or the `rcl_interfaces` services (list, get, describe, set).

use super::publish::send;
use super::NavNode;
use crate::params::file::nest;
use crate::params::settings::NodeSettings;
use crate::ros::rcl::{param_services, parameters};
use crate::wire::msg::StringMsg;
use ros2_client::dds::Server;
use ros2_client::log::LogLevel;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use ros2_client::{Message, ReadResult, RmwRequestId};
use serde_yaml_ng::Value;
use std::collections::BTreeMap;

/// Parameters one request may set: each is validated with the whole configuration, inline with
/// the INS path, so a request's cost is bounded (the annotated file has 108).
const MAX_PARAMETERS_PER_REQUEST: usize = 512;

impl NavNode {
    /// The parameters in force, flat (`filter.jazwinski.window`): what the services list and get.
    fn in_force(&self) -> BTreeMap<String, Value> {
        parameters::flatten(&serde_yaml_ng::to_value(&self.settings).unwrap_or(Value::Null))
    }

    /// A request as it may be applied: not empty, bounded, settable names only, each value coerced
    /// to the type in force (`before`).
    fn admissible(&self, req: BTreeMap<String, Value>, before: &BTreeMap<String, Value>) -> Result<BTreeMap<String, Value>, String> {
        if req.is_empty() {
            return Err("empty request".into());
        }
        if req.len() > MAX_PARAMETERS_PER_REQUEST {
            return Err(format!("{} parameters in one request; at most {MAX_PARAMETERS_PER_REQUEST}", req.len()));
        }
        if let Some(why) = req.keys().find_map(|k| parameters::read_only_reason(k)) {
            return Err(why);
        }
        if let Some(why) = req.keys().find_map(|k| parameters::settable(k, before, &self.options).err()) {
            return Err(why);
        }
        Ok(req
            .into_iter()
            .map(|(k, v)| {
                let v = parameters::coerce(before.get(&k), v);
                (k, v)
            })
            .collect())
    }

    /// Change parameters while running, all or none. Only `filter.*` can change (read-only
    /// otherwise); the request is merged into the start-up parameters and validated exactly as a
    /// parameter file is; the pipeline is reconfigured from the running estimate; the change goes
    /// out on `/parameter_events`. Returns what changed, or why nothing did.
    fn apply(&mut self, req: BTreeMap<String, Value>) -> Result<String, String> {
        let before = self.in_force();
        let req = self.admissible(req, &before)?;
        // the start-up parameters as leaves, so a group-valued `-p filter:="{…}"` keeps its other
        // members when one of them changes (nest() is what from_params reads them with)
        let mut params = parameters::flatten(&nest(&self.params).map_err(|e| e.to_string())?);
        parameters::merge(&mut params, &req);
        let s = NodeSettings::from_params(&params).map_err(|e| e.to_string())?;
        if s.filter.gnss_fix.enabled != self.settings.filter.gnss_fix.enabled {
            return Err("`filter.gnss_fix.enabled` decides the subscription of /gnss/fix: restart the node to change it".into());
        }
        // the same configuration again (`ros2 param load` of the file in force) keeps the running
        // estimator's state: windows, q̂, the bank's learnt weights
        // no pipeline (unconfigured): the next configure builds it from these
        if let Some(p) = self.pipeline.as_mut().filter(|_| s.filter != self.settings.filter) {
            p.reconfigure(s.filter.clone()).map_err(|e| e.to_string())?;
        }
        self.settings = s;
        self.params = params;
        let event = parameters::diff(&before, &self.in_force());
        self.announce(&event);
        Ok(req
            .iter()
            .map(|(k, v)| format!("{k}={}", serde_yaml_ng::to_string(v).unwrap_or_default().trim()))
            .collect::<Vec<_>>()
            .join(", "))
    }

    /// A change on `/parameter_events` (rcl_interfaces/msg/ParameterEvent), as rclcpp sends it.
    fn announce(&mut self, e: &parameters::Event) {
        if e.is_empty() {
            return;
        }
        let ps = |v: &[(String, Value)]| v.iter().map(|(n, x)| raw::Parameter { name: n.clone(), value: parameters::to_ros(x) }).collect();
        let m = raw::ParameterEvent {
            stamp: ros2_client::builtin_interfaces::Time::from_nanos((self.now_s() * 1e9) as i64),
            node: self.fqn.clone(),
            new_parameters: ps(&e.new),
            changed_parameters: ps(&e.changed),
            deleted_parameters: ps(&e.deleted),
        };
        send(&mut self.publish_failures, &self.pubs.param_events, m);
    }

    /// Log the outcome of a change and say it in the `~/parameter_result` form (`ok: …`/`error: …`).
    fn outcome(&self, via: &str, r: &Result<String, String>) -> String {
        match r {
            Ok(applied) => {
                let m = format!("ok: {applied} (estimator now {})", self.estimator_name());
                self.say(LogLevel::Info, &format!("{via}: {m}"));
                m
            }
            Err(e) => {
                self.say(LogLevel::Warn, &format!("{via} refused: {e}"));
                format!("error: {e}")
            }
        }
    }

    /// `~/parameter_request`: a YAML mapping of parameters, applied all or none; the outcome on
    /// `~/parameter_result`.
    pub(super) fn on_parameter_request(&mut self, text: &str) {
        let result = request_mapping(text).and_then(|req| self.apply(req));
        let msg = self.outcome("parameter request", &result);
        send(&mut self.publish_failures, &self.pubs.param_result, StringMsg { data: msg });
    }

    pub(super) fn list_parameters(&self, req: &ListParametersRequest) -> ListParametersResponse {
        let f = self.in_force();
        let (names, prefixes) = parameters::list(f.keys(), &req.prefixes, req.depth);
        ListParametersResponse { result: ListParametersResult { names, prefixes } }
    }

    pub(super) fn get_parameters(&self, req: &GetParametersRequest) -> GetParametersResponse {
        let f = self.in_force();
        // an unknown name is NOT_SET, as rclpy answers (`ros2 param get` prints "Parameter not set")
        GetParametersResponse { values: req.names.iter().map(|n| parameters::to_ros(f.get(n).unwrap_or(&Value::Null))).collect() }
    }

    pub(super) fn get_parameter_types(&self, req: &GetParameterTypesRequest) -> GetParameterTypesResponse {
        let f = self.in_force();
        GetParameterTypesResponse { values: req.names.iter().map(|n| f.get(n).map(parameters::type_of).unwrap_or(0)).collect() }
    }

    pub(super) fn describe_parameters(&self, req: &DescribeParametersRequest) -> DescribeParametersResponse {
        let f = self.in_force();
        DescribeParametersResponse {
            values: req.names.iter().map(|n| parameters::descriptor(&self.descriptions, &self.options, n, f.get(n))).collect(),
        }
    }

    /// `set_parameters`: each parameter on its own, in order (rclcpp's semantics).
    pub(super) fn set_parameters(&mut self, req: &SetParametersRequest) -> SetParametersResponse {
        let results = req
            .parameter
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if i >= MAX_PARAMETERS_PER_REQUEST {
                    let reason = format!("more than {MAX_PARAMETERS_PER_REQUEST} parameters in one request: not applied");
                    return raw::SetParametersResult { successful: false, reason };
                }
                let r = one_change(p).and_then(|c| self.apply(c));
                self.outcome("set_parameters", &r);
                raw::SetParametersResult { successful: r.is_ok(), reason: r.err().unwrap_or_default() }
            })
            .collect();
        SetParametersResponse { results }
    }

    /// `set_parameters_atomically`: all or none.
    pub(super) fn set_parameters_atomically(&mut self, req: &SetParametersRequest) -> SetParametersAtomicallyResponse {
        if req.parameter.is_empty() {
            // rclcpp: nothing to set is a success
            return SetParametersAtomicallyResponse { result: raw::SetParametersResult { successful: true, reason: String::new() } };
        }
        let mut all = BTreeMap::new();
        let r = req.parameter.iter().try_for_each(|p| one_change(p).map(|c| all.extend(c))).and_then(|_| self.apply(all));
        self.outcome("set_parameters_atomically", &r);
        SetParametersAtomicallyResponse { result: raw::SetParametersResult { successful: r.is_ok(), reason: r.err().unwrap_or_default() } }
    }

    /// One request to `service` from the server of mapping `m`: answered by `respond`, or counted
    /// when it does not decode in that mapping.
    pub(super) fn answer<Q, A>(
        &mut self,
        m: usize,
        service: &str,
        server: &Server<Q, A>,
        r: ReadResult<(RmwRequestId, Q)>,
        respond: impl FnOnce(&mut Self, &Q) -> A,
    ) where
        Q: Message + 'static,
        A: Message + 'static,
    {
        match r {
            Ok((id, req)) => {
                let a = respond(self, &req);
                self.reply(service, server.send_response(id, a));
            }
            Err(e) => self.bad_request(m, service, &e),
        }
    }

    /// A reply that could not be sent (the client is gone): counted, said once per power of two.
    fn reply<E: std::fmt::Debug>(&mut self, service: &str, r: Result<(), E>) {
        if let Err(e) = r {
            self.publish_failures += 1;
            if self.publish_failures.is_power_of_two() {
                self.say(LogLevel::Warn, &format!("{service}: reply not sent: {e:?}"));
            }
        }
    }

    /// A request that does not decode in mapping `m`: counted. Every request reaches both mappings'
    /// servers and decodes in one, so this is normal (no log): a request in neither shows as a
    /// client that gets no reply, and as both counters rising.
    fn bad_request(&mut self, m: usize, service: &str, e: &dyn std::fmt::Display) {
        self.bad_requests[m] += 1;
        let mapping = param_services::mapping_name(param_services::MAPPINGS[m]);
        log::debug!(target: "nav_correction", "{service}: a request did not decode in the {mapping} mapping: {e}");
    }
}

/// The text of a `~/parameter_request` as flat parameter names → values.
fn request_mapping(text: &str) -> Result<BTreeMap<String, Value>, String> {
    let v: Value = serde_yaml_ng::from_str(text).map_err(|e| format!("not YAML: {e}"))?;
    if !matches!(v, Value::Mapping(_)) {
        return Err("expected a mapping of parameter names to values".into());
    }
    Ok(parameters::flatten(&v).into_iter().filter(|(k, _)| !k.is_empty()).collect())
}

fn one_change(p: &raw::Parameter) -> Result<BTreeMap<String, Value>, String> {
    let v = parameters::from_ros(&p.value).map_err(|e| format!("`{}`: {e}", p.name))?;
    Ok(BTreeMap::from([(p.name.clone(), v)]))
}
