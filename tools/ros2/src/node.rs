//! A ROS 2 node on a Zenoh session, as `rmw_zenoh_cpp` would make it: the node's liveliness token, and
//! publishers and subscriptions that announce themselves with theirs, publish on the topic's key expression
//! with rmw_zenoh's attachment, and take CDR payloads.
//!
//! The session is the caller's (rtd-bridge opens one for everything it carries). Not here: services,
//! actions, parameters, TRANSIENT_LOCAL durability, the graph of other nodes.

use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::msg::RosType;
use crate::rmw::{self, Attachment, EntityKind, NodeId, Qos};

/// A ROS 2 node: its identity and its liveliness token (dropped with it).
#[derive(Debug)]
pub struct Node {
    session: Session,
    id: NodeId,
    next_entity: u32,
    _token: LivelinessToken,
}

/// A publisher on one topic.
#[derive(Debug)]
pub struct Publisher {
    inner: zenoh::pubsub::Publisher<'static>,
    gid: [u8; rmw::GID_LEN],
    sequence: i64,
    keyexpr: String,
    _token: LivelinessToken,
}

/// A subscription to one topic: samples queue until taken.
#[derive(Debug)]
pub struct Subscription {
    inner: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    keyexpr: String,
    _token: LivelinessToken,
}

impl Node {
    /// Declares node `name` in `namespace` (`/` for none) of ROS domain `domain` on `session`.
    ///
    /// # Errors
    /// Zenoh's, when the token cannot be declared.
    pub fn new(session: &Session, domain: u32, namespace: &str, name: &str) -> zenoh::Result<Self> {
        let id = NodeId {
            domain,
            zid: session.zid().to_string(),
            node: 0,
            namespace: namespace.to_owned(),
            name: name.to_owned(),
        };
        let token = session.liveliness().declare_token(rmw::node_token(&id)).wait()?;
        Ok(Self {
            session: session.clone(),
            id,
            next_entity: 1,
            _token: token,
        })
    }

    /// The node's identity (domain, session id, names).
    pub fn id(&self) -> &NodeId {
        &self.id
    }

    /// A topic name made fully qualified: relative names are put under the node's namespace.
    pub fn qualify(&self, topic: &str) -> String {
        if topic.starts_with('/') {
            topic.to_owned()
        } else {
            format!("{}/{topic}", self.id.namespace.trim_end_matches('/'))
        }
    }

    fn entity(&mut self, kind: EntityKind, topic: &str, ty: RosType, qos: Qos) -> (String, String) {
        let topic = self.qualify(topic);
        let entity = self.next_entity;
        self.next_entity += 1;
        let token = rmw::entity_token(&self.id, entity, kind, &topic, ty.dds_name, ty.hash, qos);
        let keyexpr = rmw::topic_keyexpr(self.id.domain, &topic, ty.dds_name, ty.hash);
        (token, keyexpr)
    }

    /// A publisher of `ty` on `topic`, announced with `qos`.
    ///
    /// # Errors
    /// Zenoh's.
    pub fn publisher(&mut self, topic: &str, ty: RosType, qos: Qos) -> zenoh::Result<Publisher> {
        let (token, keyexpr) = self.entity(EntityKind::Publisher, topic, ty, qos);
        let inner = self.session.declare_publisher(keyexpr.clone()).wait()?;
        let gid = rmw::gid(&token);
        let token = self.session.liveliness().declare_token(token).wait()?;
        Ok(Publisher {
            inner,
            gid,
            sequence: 0,
            keyexpr,
            _token: token,
        })
    }

    /// A subscription to `ty` on `topic`, announced with `qos`.
    ///
    /// # Errors
    /// Zenoh's.
    pub fn subscription(&mut self, topic: &str, ty: RosType, qos: Qos) -> zenoh::Result<Subscription> {
        let (token, keyexpr) = self.entity(EntityKind::Subscription, topic, ty, qos);
        let inner = self.session.declare_subscriber(keyexpr.clone()).wait()?;
        let token = self.session.liveliness().declare_token(token).wait()?;
        Ok(Subscription {
            inner,
            keyexpr,
            _token: token,
        })
    }
}

impl Publisher {
    /// Publishes one CDR payload with the next sequence number, stamped now.
    ///
    /// # Errors
    /// Zenoh's.
    pub fn publish(&mut self, payload: Vec<u8>) -> zenoh::Result<()> {
        self.sequence += 1;
        let timestamp_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX));
        let attachment = Attachment {
            sequence: self.sequence,
            timestamp_ns,
            gid: self.gid,
        };
        self.inner
            .put(payload)
            .attachment(attachment.to_bytes().to_vec())
            .wait()
    }

    /// The key expression it publishes on.
    pub fn keyexpr(&self) -> &str {
        &self.keyexpr
    }

    /// Samples published.
    pub fn published(&self) -> u64 {
        u64::try_from(self.sequence).unwrap_or(0)
    }
}

impl Subscription {
    /// The next queued payload, if any.
    ///
    /// # Errors
    /// Zenoh's (the session closed).
    pub fn try_recv(&self) -> zenoh::Result<Option<Vec<u8>>> {
        Ok(self
            .inner
            .try_recv()?
            .map(|s| s.payload().to_bytes().into_owned()))
    }

    /// The key expression it listens on.
    pub fn keyexpr(&self) -> &str {
        &self.keyexpr
    }
}
