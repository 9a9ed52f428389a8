//! The node's endpoints: the final topic names, each endpoint's QoS (overrides validated before
//! the participant exists), the sensor readers with their best-effort companions, the publishers
//! and the parameter services, and the streams the loop selects over.

use super::inputs::Taken;
use crate::fusion::Input;
use crate::params::qos::{QosOverrides, Role};
use crate::params::settings::{node_topics as t, NodeSettings};
use crate::ros::qos::{self, QosWatch};
use crate::ros::rcl::args::RosArgs;
use crate::ros::rcl::context::{self, make_context, new_node, DiscoveryRange};
use crate::ros::rcl::lifecycle::{Lifecycle, LifecycleServers};
use crate::ros::rcl::param_services::{self, ParamServers};
use crate::ros::RosError;
use crate::wire::convert::*;
use crate::wire::msg::*;
use futures::stream::{BoxStream, Fuse, FusedStream};
use futures::StreamExt;
use ros2_client::dds::rustdds::DomainParticipantStatusListener;
use ros2_client::dds::{Node, Publisher, Server, Subscription};
use ros2_client::parameters::raw;
use ros2_client::{Context, Message, MessageInfo, QosProfile, ReadError, ReadResult, RmwRequestId};

/// The final name of every topic of the node.
pub(super) struct Names {
    pub(super) ins: String,
    pub(super) gnss: String,
    pub(super) diss: String,
    pub(super) prec: String,
    pub(super) fix: String,
    clock: String,
    preq: String,
    cor: String,
    odo: String,
    est: String,
    diag: String,
    pres: String,
    nav_fix: String,
    tf: String,
}

impl Names {
    fn resolve(args: &RosArgs, name: &str, fqn: &str) -> Self {
        let n = |default: &str| context::topic_name(args, name, fqn, default);
        Names {
            ins: n(t::INS),
            gnss: n(t::GNSS_VELOCITY),
            diss: n(t::DISS),
            prec: n(t::PRECESSION),
            fix: n(t::GNSS_FIX),
            clock: n(t::CLOCK),
            preq: n(t::PARAMETER_REQUEST),
            cor: n(t::CORRECTED),
            odo: n(t::ODOMETRY),
            est: n(t::ERROR_ESTIMATE),
            diag: n(t::DIAGNOSTICS),
            pres: n(t::PARAMETER_RESULT),
            nav_fix: n(t::FIX),
            tf: n(t::TF),
        }
    }

    /// The sensor inputs always subscribed.
    fn sensors(&self) -> impl Iterator<Item = &String> {
        [&self.ins, &self.gnss, &self.diss, &self.prec].into_iter()
    }

    /// A sensor input (which has a companion reader unless an override fixes its reliability).
    fn is_input(&self, n: &str) -> bool {
        self.sensors().any(|s| s == n) || n == self.fix
    }
}

/// Each endpoint's QoS: the node's default for it with its override applied.
///
/// Each sensor input has a reliable reader (lossless from reliable publishers: repaired, flow
/// controlled) and, unless an override sets its reliability, a best-effort companion that fuses
/// the publishers the reliable one cannot match (sensor-data QoS). /clock is best effort.
/// docs/ros.md, "QoS".
struct Profiles<'a> {
    overrides: &'a QosOverrides,
    depth: u32,
    clock: &'a str,
    /// `/tf`: keep-last `TF_QOS_DEPTH` as tf2_ros's TransformBroadcaster.
    tf: &'a str,
}

impl Profiles<'_> {
    fn override_of(&self, n: &str, role: Role) -> Option<&crate::params::qos::EndpointOverride> {
        let o = self.overrides.get(n);
        o.and_then(|t| if role == Role::Subscription { t.subscription.as_ref() } else { t.publisher.as_ref() })
    }

    fn profile(&self, n: &str, role: Role) -> QosProfile {
        let base = if role == Role::Subscription && n == self.clock { qos::best_effort(self.depth) } else { qos::reliable(self.depth) };
        let base = if role == Role::Publisher && n == self.tf { qos::reliable(crate::wire::outputs::TF_QOS_DEPTH) } else { base };
        qos::apply(&base, self.override_of(n, role), self.depth)
    }

    fn companion(&self, n: &str) -> Option<QosProfile> {
        let o = self.override_of(n, Role::Subscription);
        let fixed = o.and_then(|o| o.reliability).is_some_and(|r| r != crate::params::qos::ReliabilityKind::SystemDefault);
        (!fixed).then(|| qos::apply(&qos::best_effort(self.depth), o, self.depth))
    }

    /// Every endpoint's QoS in ROS 2's words, for the start-up line.
    fn summary(&self, endpoints: &[(String, Role)], names: &Names) -> String {
        endpoints
            .iter()
            .map(|(n, r)| {
                let c = if *r == Role::Subscription && names.is_input(n) { self.companion(n) } else { None };
                let c = c.map(|c| format!(" + companion {}", qos::describe(&c))).unwrap_or_default();
                format!("{n} {}{c}", qos::describe(&self.profile(n, *r)))
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn dds(what: &str, e: ros2_client::CreateError) -> RosError {
    RosError::Dds(format!("{what}: {e}"))
}

/// Creates our endpoints on the node, each registered with the QoS watch.
struct Factory<'a> {
    node: &'a mut Node,
    profiles: &'a Profiles<'a>,
    watch: QosWatch,
}

impl Factory<'_> {
    fn subscription_with<M: 'static>(&mut self, n: &str, ty: (&str, &str), q: QosProfile) -> Result<Subscription<M>, RosError> {
        let t = context::topic(self.node, n, ty, &q)?;
        let e = self.node.create_subscription(&t, Some(q.clone())).map_err(|e| dds("subscription", e))?;
        self.watch.endpoint(e.guid(), n, Role::Subscription, &q);
        Ok(e)
    }

    fn subscription<M: 'static>(&mut self, n: &str, ty: (&str, &str)) -> Result<Subscription<M>, RosError> {
        let q = self.profiles.profile(n, Role::Subscription);
        self.subscription_with(n, ty, q)
    }

    fn publisher<M: serde::Serialize>(&mut self, n: &str, ty: (&str, &str)) -> Result<Publisher<M>, RosError> {
        let q = self.profiles.profile(n, Role::Publisher);
        let t = context::topic(self.node, n, ty, &q)?;
        let e = self.node.create_publisher(&t, Some(q.clone())).map_err(|e| dds("publisher", e))?;
        self.watch.endpoint(e.guid(), n, Role::Publisher, &q);
        Ok(e)
    }

    /// An input's reliable reader and its best-effort companion, if any.
    fn input<M: 'static>(&mut self, n: &str, ty: (&str, &str)) -> Result<Readers<M>, RosError> {
        let primary = self.subscription(n, ty)?;
        let companion = match self.profiles.companion(n) {
            Some(q) => {
                let c = self.subscription_with(n, ty, q.clone())?;
                self.watch.companion(primary.guid(), c.guid(), &q);
                Some(c)
            }
            None => None,
        };
        Ok((primary, companion))
    }
}

/// An input's reliable reader and its best-effort companion (none when an override fixes the
/// reliability).
pub(super) type Readers<M> = (Subscription<M>, Option<Subscription<M>>);

pub(super) struct Publishers {
    pub(super) corrected: Publisher<CorrectedNavigation>,
    pub(super) odometry: Publisher<Odometry>,
    pub(super) estimate: Publisher<ErrorEstimate>,
    pub(super) diagnostics: Publisher<DiagnosticArray>,
    pub(super) param_result: Publisher<StringMsg>,
    /// `/nav/fix`: the corrected position.
    pub(super) fix: Publisher<NavSatFix>,
    /// `/tf` (none with `publish_tf: false`).
    pub(super) tf: Option<Publisher<TFMessage>>,
    /// `/parameter_events`.
    pub(super) param_events: Publisher<raw::ParameterEvent>,
}

/// What the node owns: its node handle, publishers and QoS watch.
pub(super) struct Opened {
    pub(super) node: Node,
    pub(super) fqn: String,
    pub(super) names: Names,
    pub(super) pubs: Publishers,
    pub(super) watch: QosWatch,
    /// Every endpoint's QoS, for the start-up line.
    pub(super) qos_summary: String,
    /// `~/transition_event`.
    pub(super) life_events: Publisher<crate::wire::lifecycle::TransitionEvent>,
    pub(super) domain: u16,
    pub(super) range: DiscoveryRange,
}

/// What the loop reads: the readers, the parameter services and the participant's status events.
pub(super) struct Sources {
    /// Kept for the participant's lifetime.
    _ctx: Context,
    pub(super) status: DomainParticipantStatusListener,
    ins: Readers<InsSolution>,
    gnss: Readers<TwistWithCovarianceStamped>,
    diss: Readers<DopplerVelocity>,
    prec: Readers<PrecessionAngles>,
    fix: Option<Readers<NavSatFix>>,
    pub(super) clock: Option<Subscription<Clock>>,
    pub(super) preq: Subscription<StringMsg>,
    pub(super) servers: [ParamServers; 2],
    /// `~/reset` (std_srvs/Trigger), one server per mapping.
    pub(super) reset: [Server<TriggerRequest, TriggerResponse>; 2],
    pub(super) lifecycle: [LifecycleServers; 2],
}

/// Open the node `namespace`/`name` with every endpoint `settings` call for.
pub(super) fn open(args: &RosArgs, name: &str, namespace: &str, settings: &NodeSettings) -> Result<(Opened, Sources), RosError> {
    let fqn = crate::params::file::fqn(namespace, name);
    let names = Names::resolve(args, name, &fqn);
    let endpoints = settings.endpoints(|default| context::topic_name(args, name, &fqn, default));
    crate::params::qos::validate(&settings.qos_overrides, &endpoints)?;
    // the participant only once the overrides are known to be valid
    let (ctx, domain, range) = make_context()?;
    // listen before any endpoint exists so no QoS mismatch is missed
    let status = ctx.domain_participant().status_listener();
    let mut node = new_node(&ctx, args, namespace, name)?;
    let profiles = Profiles { overrides: &settings.qos_overrides, depth: settings.qos_depth, clock: &names.clock, tf: &names.tf };
    let mut f = Factory { node: &mut node, profiles: &profiles, watch: QosWatch::default() };
    let ins = f.input(&names.ins, ("nav_correction_msgs", "InsSolution"))?;
    let gnss = f.input(&names.gnss, ("geometry_msgs", "TwistWithCovarianceStamped"))?;
    let diss = f.input(&names.diss, ("nav_correction_msgs", "DopplerVelocity"))?;
    let prec = f.input(&names.prec, ("nav_correction_msgs", "PrecessionAngles"))?;
    let fix = if settings.filter.gnss_fix.enabled { Some(f.input(&names.fix, ("sensor_msgs", "NavSatFix"))?) } else { None };
    let clock = if settings.use_sim_time { Some(f.subscription(&names.clock, ("rosgraph_msgs", "Clock"))?) } else { None };
    let preq = f.subscription(&names.preq, ("std_msgs", "String"))?;
    let corrected = f.publisher(&names.cor, ("nav_correction_msgs", "CorrectedNavigation"))?;
    let odometry = f.publisher(&names.odo, ("nav_msgs", "Odometry"))?;
    let estimate = f.publisher(&names.est, ("nav_correction_msgs", "ErrorEstimate"))?;
    let diagnostics = f.publisher(&names.diag, ("diagnostic_msgs", "DiagnosticArray"))?;
    let param_result = f.publisher(&names.pres, ("std_msgs", "String"))?;
    let fix_pub = f.publisher(&names.nav_fix, ("sensor_msgs", "NavSatFix"))?;
    let tf = if settings.publish_tf { Some(f.publisher(&names.tf, ("tf2_msgs", "TFMessage"))?) } else { None };
    let watch = f.watch;
    let qos_summary = profiles.summary(&endpoints, &names);
    let servers = [
        ParamServers::create(&mut node, &fqn, param_services::MAPPINGS[0])?,
        ParamServers::create(&mut node, &fqn, param_services::MAPPINGS[1])?,
    ];
    let reset = param_services::trigger_servers(&mut node, &fqn, "reset")?;
    let param_events = node
        .create_publisher(&ctx.get_parameter_events_topic(), Some(param_services::parameter_events_qos()))
        .map_err(|e| dds("publisher", e))?;
    let life = Lifecycle::open(&mut node, args, name, &fqn)?;
    let pubs = Publishers { corrected, odometry, estimate, diagnostics, param_result, fix: fix_pub, tf, param_events };
    let opened = Opened { node, fqn, names, pubs, watch, qos_summary, life_events: life.events, domain, range };
    Ok((opened, Sources { _ctx: ctx, status, ins, gnss, diss, prec, fix, clock, preq, servers, lifecycle: life.servers, reset }))
}

impl Opened {
    /// The start-up line: domain, discovery, estimator, topics, QoS and parameter services.
    pub(super) fn startup_line(&self, estimator: &str, settings: &NodeSettings) -> String {
        let n = &self.names;
        format!(
            "{} up: domain {}, discovery {:?}, estimator {estimator}, sim time {}; in: {} {} {} {}{}; out: {} {} {} {} {}{}; qos: {}; parameter services for {}",
            self.fqn,
            self.domain,
            self.range,
            settings.use_sim_time,
            n.ins,
            n.gnss,
            n.diss,
            n.prec,
            if settings.filter.gnss_fix.enabled { format!(" {}", n.fix) } else { String::new() },
            n.cor,
            n.odo,
            n.est,
            n.diag,
            n.nav_fix,
            if settings.publish_tf { format!(" {}", n.tf) } else { String::new() },
            self.qos_summary,
            param_services::MAPPINGS.map(param_services::mapping_name).join(" and "),
        )
    }
}

/// A sensor input's samples as pipeline inputs, from either reader: `(from the companion, sample)`.
pub(super) type SensorStream<'a> = Fuse<BoxStream<'a, (bool, Taken)>>;

/// The sensor inputs' streams, in the inputs' order.
pub(super) struct SensorStreams<'a> {
    pub(super) ins: SensorStream<'a>,
    pub(super) gnss: SensorStream<'a>,
    pub(super) diss: SensorStream<'a>,
    pub(super) prec: SensorStream<'a>,
    pub(super) fix: Option<SensorStream<'a>>,
}

fn taken<M>(m: Result<(M, MessageInfo), ReadError>, input: fn(&M) -> Input) -> Taken {
    m.map(|(m, info)| (input(&m), info)).map_err(|e| e.to_string())
}

/// An input's readers as one stream, each sample taken as a pipeline input.
fn sensor_stream<M>(r: &Readers<M>, input: fn(&M) -> Input) -> SensorStream<'_>
where
    M: 'static + serde::de::DeserializeOwned + Send + Sync,
{
    let primary = r.0.async_stream().map(move |m| (false, taken(m, input)));
    match &r.1 {
        Some(c) => futures::stream::select(primary, c.async_stream().map(move |m| (true, taken(m, input)))).boxed().fuse(),
        None => primary.boxed().fuse(),
    }
}

impl Sources {
    pub(super) fn sensor_streams(&self) -> SensorStreams<'_> {
        SensorStreams {
            ins: sensor_stream(&self.ins, |m| Input::Ins(ins_sample(m))),
            gnss: sensor_stream(&self.gnss, |m| Input::GnssVelocity(gnss_sample(m))),
            diss: sensor_stream(&self.diss, |m| Input::Diss(diss_sample(m))),
            prec: sensor_stream(&self.prec, |m| Input::Precession(precession_sample(m))),
            fix: self.fix.as_ref().map(|r| sensor_stream(r, |m| Input::GnssFix(fix_sample(m)))),
        }
    }
}

/// A service's two servers (one per mapping) as one stream of `(mapping index, request)`.
pub(super) fn pair<Q, A>(servers: &[Server<Q, A>; 2]) -> impl FusedStream<Item = (usize, ReadResult<(RmwRequestId, Q)>)> + Unpin + '_
where
    Q: Message + 'static,
    A: Message + 'static,
{
    futures::stream::select(
        servers[0].receive_request_stream().map(|r| (0usize, r)),
        servers[1].receive_request_stream().map(|r| (1usize, r)),
    )
}

/// One service's two servers (one per mapping) as one stream of `(mapping index, request)`.
pub(super) fn both<'a, S, Q, A>(
    servers: &'a [S; 2],
    pick: impl Fn(&'a S) -> &'a Server<Q, A>,
) -> impl FusedStream<Item = (usize, ReadResult<(RmwRequestId, Q)>)> + Unpin + 'a
where
    Q: Message + 'static,
    A: Message + 'static,
{
    futures::stream::select(
        pick(&servers[0]).receive_request_stream().map(|r| (0usize, r)),
        pick(&servers[1]).receive_request_stream().map(|r| (1usize, r)),
    )
}
