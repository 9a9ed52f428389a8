//! The node's parameter server: a change is validated with the whole configuration and applied
//! all or none (reconfiguring the running pipeline), announced on `/parameter_events`, and
//! answered on `~/parameter_result` or the `rcl_interfaces` services (list, get, describe, set).

use super::publish::send;
use super::NavNode;
use crate::fusion::Output;
use crate::params::file::nest;
use crate::params::settings::NodeSettings;
use crate::ros::rcl::{param_services, parameters};
use crate::wire::msg::{StringMsg, TriggerResponse};
use ros2_client::dds::Server;
use ros2_client::log::LogLevel;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use ros2_client::{Message, ReadResult, RmwRequestId};
use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use std::time::Instant;

use parameters::MAX_PARAMETERS_PER_REQUEST;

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
            return Err(too_many(req.len()));
        }
        if let Some(why) = req.keys().find_map(|k| self.entry_refusal(k, before)) {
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

    /// Why one name cannot be set at all (read-only, or not a parameter of this node).
    fn entry_refusal(&self, name: &str, before: &BTreeMap<String, Value>) -> Option<String> {
        parameters::read_only_reason(name).or_else(|| parameters::settable(name, before, &self.options).err())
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
        // a long request (`ros2 param load`) is summed up, not listed whole in the log
        const LISTED: usize = 8;
        let mut said: Vec<String> =
            req.iter().take(LISTED).map(|(k, v)| format!("{k}={}", serde_yaml_ng::to_string(v).unwrap_or_default().trim())).collect();
        if req.len() > LISTED {
            said.push(format!("… {} parameters in all", req.len()));
        }
        Ok(said.join(", "))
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
    fn outcome(&self, via: &str, r: &Result<String, String>, started: Instant) -> String {
        let ms = started.elapsed().as_secs_f64() * 1e3;
        match r {
            Ok(applied) => {
                let m = format!("ok: {applied} (estimator now {})", self.estimator_name());
                self.say(LogLevel::Info, &format!("{via}: {m}; applied in one reconfiguration in {ms:.1} ms"));
                m
            }
            Err(e) => {
                self.say(LogLevel::Warn, &format!("{via} refused ({ms:.1} ms): {e}"));
                format!("error: {e}")
            }
        }
    }

    /// `~/parameter_request`: a YAML mapping of parameters, applied all or none; the outcome on
    /// `~/parameter_result`.
    pub(super) fn on_parameter_request(&mut self, text: &str) {
        let started = Instant::now();
        let result = request_mapping(text).and_then(|req| self.apply(req));
        let msg = self.outcome("parameter request", &result, started);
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

    /// `set_parameters`: one request is one reconfiguration (issue 23). Every entry is checked,
    /// then all of them are validated together and applied in one rebuild (a name given twice:
    /// the later value, as rclcpp applies them in order). A refused request changes nothing and
    /// answers each entry: the offending ones with their reason, the others "not applied".
    /// (rclcpp applies the entries one by one; 600 of them were 600 rebuilds inline with the INS
    /// path, 2.2 s, and the node lost INS samples meanwhile.)
    pub(super) fn set_parameters(&mut self, req: &SetParametersRequest) -> SetParametersResponse {
        let started = Instant::now();
        let names: Vec<String> = req.parameter.iter().map(|p| p.name.clone()).collect();
        if names.is_empty() {
            return SetParametersResponse { results: Vec::new() };
        }
        let answer = |r: Vec<(bool, String)>| SetParametersResponse {
            results: parameters::fit_reasons(r)
                .into_iter()
                .map(|(successful, reason)| raw::SetParametersResult { successful, reason })
                .collect(),
        };
        if names.len() > MAX_PARAMETERS_PER_REQUEST {
            let why = too_many(names.len());
            self.outcome("set_parameters", &Err(why.clone()), started);
            return answer(names.iter().map(|_| (false, why.clone())).collect());
        }
        let before = self.in_force();
        let mut all = BTreeMap::new();
        let mut bad = Vec::new();
        for (i, p) in req.parameter.iter().enumerate() {
            match one_change(p) {
                Ok(c) => match self.entry_refusal(&p.name, &before) {
                    Some(why) => bad.push((i, why)),
                    None => all.extend(c),
                },
                Err(why) => bad.push((i, why)),
            }
        }
        let r = if bad.is_empty() { self.apply(all) } else { Err(bad[0].1.clone()) };
        self.outcome("set_parameters", &r, started);
        match r {
            Ok(_) => answer(names.iter().map(|_| (true, String::new())).collect()),
            Err(why) => {
                if bad.is_empty() {
                    bad = parameters::offending(&names, &why).into_iter().map(|i| (i, why.clone())).collect();
                }
                answer(parameters::refused_results(&names, &bad, &why))
            }
        }
    }

    /// `set_parameters_atomically`: all or none, one reconfiguration, the same limit.
    pub(super) fn set_parameters_atomically(&mut self, req: &SetParametersRequest) -> SetParametersAtomicallyResponse {
        let started = Instant::now();
        if req.parameter.is_empty() {
            // rclcpp: nothing to set is a success
            return SetParametersAtomicallyResponse { result: raw::SetParametersResult { successful: true, reason: String::new() } };
        }
        let r = if req.parameter.len() > MAX_PARAMETERS_PER_REQUEST {
            Err(too_many(req.parameter.len()))
        } else {
            let mut all = BTreeMap::new();
            req.parameter.iter().try_for_each(|p| one_change(p).map(|c| all.extend(c))).and_then(|_| self.apply(all))
        };
        self.outcome("set_parameters_atomically", &r, started);
        SetParametersAtomicallyResponse { result: raw::SetParametersResult { successful: r.is_ok(), reason: r.err().unwrap_or_default() } }
    }

    /// `~/reset` (std_srvs/Trigger): the estimate restarts from the configured prior
    /// ([`crate::fusion::Pipeline::reset_estimate`]); the notice saying what was reset goes to the
    /// log and /rosout, the count to /diagnostics (`requested_resets`), and the reply says it too.
    pub(super) fn reset(&mut self) -> TriggerResponse {
        let Some(pipeline) = self.pipeline.as_mut() else {
            let message = "no estimate to reset: the node is not configured (lifecycle state unconfigured)".to_string();
            self.say(LogLevel::Warn, &format!("reset refused: {message}"));
            return TriggerResponse { success: false, message };
        };
        match pipeline.reset_estimate() {
            Ok(step) => {
                let message = step
                    .outputs
                    .iter()
                    .find_map(|o| if let Output::Notice { text, .. } = o { Some(text.clone()) } else { None })
                    .unwrap_or_else(|| "estimate reset".into());
                self.emit(step.outputs);
                TriggerResponse { success: true, message }
            }
            Err(e) => {
                let message = format!("reset refused: {e}");
                self.say(LogLevel::Warn, &message);
                TriggerResponse { success: false, message }
            }
        }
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

fn too_many(n: usize) -> String {
    format!("{n} parameters in one request; at most {MAX_PARAMETERS_PER_REQUEST}: nothing applied")
}

fn one_change(p: &raw::Parameter) -> Result<BTreeMap<String, Value>, String> {
    let v = parameters::from_ros(&p.value).map_err(|e| format!("`{}`: {e}", p.name))?;
    Ok(BTreeMap::from([(p.name.clone(), v)]))
}
