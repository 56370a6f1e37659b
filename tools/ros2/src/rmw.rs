//! rmw_zenoh's conventions (ros2/rmw_zenoh `docs/design.md`), as strings and bytes: what a ROS 2 machine
//! running `rmw_zenoh_cpp` expects to find on Zenoh.
//!
//! - A topic's data key expression: `<domain>/<topic without its leading and trailing '/'>/<DDS type
//!   name>/<RIHS01 hash>` ([`topic_keyexpr`]).
//! - Liveliness tokens for the graph (`ros2 node list`, `ros2 topic info`): a node is
//!   `@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node name>`, a publisher or
//!   subscription adds `<entity id>` in the fourth place and `/<topic>/<type>/<hash>/<qos>` at the end, each
//!   name "mangled" (`/` written `%`; the root namespace and an unset enclave are `%`)
//!   ([`node_token`], [`entity_token`]).
//! - The QoS part of a token: `reliability:durability:history,depth:deadline:lifespan:liveliness`, every
//!   field left empty where it equals rmw_zenoh's default (reliable, volatile, keep-last 42, infinite
//!   durations, automatic liveliness) ([`Qos::to_keyexpr`]).
//! - The attachment of every published sample: sequence number (i64 LE), source timestamp (ns since the
//!   UNIX epoch, i64 LE), the GID's length as one byte (16) and the 16-byte GID ([`Attachment`]).
//!
//! The GID here is a 128-bit FNV-1a hash of the entity's token, not rmw_zenoh's XXH3 hash of it: a ROS 2
//! subscriber only compares GIDs (message info, matching), so any stable unique value serves. Not here:
//! services, actions, TRANSIENT_LOCAL publication caches, the Zenoh session itself (`crate::node`).

/// The admin space of liveliness tokens.
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// The GID's length in bytes (`RMW_GID_STORAGE_SIZE` as rmw_zenoh fills it).
pub const GID_LEN: usize = 16;

/// What a liveliness token announces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A message publisher (`MP`).
    Publisher,
    /// A message subscription (`MS`).
    Subscription,
}

impl EntityKind {
    /// The token's code.
    pub const fn code(self) -> &'static str {
        match self {
            Self::Node => "NN",
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// QoS reliability (rmw's enumeration values).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reliability {
    /// `RMW_QOS_POLICY_RELIABILITY_RELIABLE` (1), rmw_zenoh's default.
    Reliable = 1,
    /// `RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT` (2).
    BestEffort = 2,
}

/// The QoS a token announces (history is keep-last; deadline, lifespan and liveliness are the defaults).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliability.
    pub reliability: Reliability,
    /// Keep-last depth.
    pub depth: u32,
}

/// rmw_zenoh's default history depth (used when a profile asks for 0).
const DEFAULT_DEPTH: u32 = 42;

impl Qos {
    /// ROS 2's default profile (`rclcpp::QoS(10)`: reliable, volatile, keep-last 10), which
    /// `joint_state_broadcaster`, `/diagnostics` publishers and trajectory controllers use.
    pub const DEFAULT_10: Self = Self {
        reliability: Reliability::Reliable,
        depth: 10,
    };

    /// The token's QoS part.
    pub fn to_keyexpr(&self) -> String {
        let reliability = match self.reliability {
            Reliability::Reliable => String::new(),
            r => (r as u8).to_string(),
        };
        let depth = if self.depth == DEFAULT_DEPTH {
            String::new()
        } else {
            self.depth.to_string()
        };
        // durability (volatile: default) : history (keep-last: default),depth : deadline : lifespan : liveliness
        format!("{reliability}::,{depth}:,:,:,,")
    }
}

/// `/` → `%`, and an empty name → `%`.
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".to_owned()
    } else {
        name.replace('/', "%")
    }
}

/// The data key expression of `topic` (a fully qualified name such as `/joint_states`) of `dds_name`/`hash`.
pub fn topic_keyexpr(domain: u32, topic: &str, dds_name: &str, hash: &str) -> String {
    let name = topic.trim_start_matches('/').trim_end_matches('/');
    format!("{domain}/{name}/{dds_name}/{hash}")
}

/// Who announces: the Zenoh session and the node within it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeId {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The Zenoh session id, as Zenoh prints it (lower-case hex).
    pub zid: String,
    /// The node's id within the session.
    pub node: u32,
    /// The namespace, `/` for none.
    pub namespace: String,
    /// The node name.
    pub name: String,
}

impl NodeId {
    fn prefix(&self, entity: u32, kind: EntityKind) -> String {
        let ns = if self.namespace == "/" {
            ""
        } else {
            self.namespace.as_str()
        };
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity}/{}/%/{}/{}",
            self.domain,
            self.zid,
            self.node,
            kind.code(),
            mangle(ns),
            mangle(&self.name)
        )
    }
}

/// The node's liveliness token.
pub fn node_token(node: &NodeId) -> String {
    node.prefix(node.node, EntityKind::Node)
}

/// A publisher's or subscription's liveliness token (`entity` unique within the node's session).
pub fn entity_token(
    node: &NodeId,
    entity: u32,
    kind: EntityKind,
    topic: &str,
    dds_name: &str,
    hash: &str,
    qos: Qos,
) -> String {
    format!(
        "{}/{}/{dds_name}/{hash}/{}",
        node.prefix(entity, kind),
        mangle(topic),
        qos.to_keyexpr()
    )
}

/// A GID for an entity: 128-bit FNV-1a of its liveliness token.
pub fn gid(token: &str) -> [u8; GID_LEN] {
    const PRIME: u128 = 0x0000_0000_0100_0000_0000_0000_0000_013b;
    const OFFSET: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    let h = token
        .bytes()
        .fold(OFFSET, |h, b| (h ^ u128::from(b)).wrapping_mul(PRIME));
    h.to_le_bytes()
}

/// The attachment rmw_zenoh puts on every sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number, from 1.
    pub sequence: i64,
    /// Source timestamp, ns since the UNIX epoch.
    pub timestamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; GID_LEN],
}

/// The attachment's length in bytes.
pub const ATTACHMENT_LEN: usize = 8 + 8 + 1 + GID_LEN;

impl Attachment {
    /// The bytes.
    pub fn to_bytes(&self) -> [u8; ATTACHMENT_LEN] {
        let mut out = [0u8; ATTACHMENT_LEN];
        out[..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..16].copy_from_slice(&self.timestamp_ns.to_le_bytes());
        out[16] = GID_LEN as u8;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// Reads an attachment; `None` if it is not rmw_zenoh's layout.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != ATTACHMENT_LEN || usize::from(bytes[16]) != GID_LEN {
            return None;
        }
        let sequence = i64::from_le_bytes(bytes[..8].try_into().ok()?);
        let timestamp_ns = i64::from_le_bytes(bytes[8..16].try_into().ok()?);
        let gid = bytes[17..].try_into().ok()?;
        Some(Self {
            sequence,
            timestamp_ns,
            gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

    fn talker(zid: &str, name: &str, namespace: &str) -> NodeId {
        NodeId {
            domain: 2,
            zid: zid.to_owned(),
            node: 0,
            namespace: namespace.to_owned(),
            name: name.to_owned(),
        }
    }

    // The examples of rmw_zenoh's docs/design.md, written here from their published form.
    #[test]
    fn key_expressions_match_the_design_documents_examples() {
        assert_eq!(
            topic_keyexpr(0, "/chatter", "std_msgs::msg::dds_::String_", STRING_HASH),
            format!("0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
        );
        assert_eq!(
            topic_keyexpr(0, "/robot1/chatter", "std_msgs::msg::dds_::String_", STRING_HASH),
            format!("0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
        );
        let listener = talker("aac3178e146ba6f1fc6e6a4085e77f21", "listener", "/");
        assert_eq!(
            node_token(&listener),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
        );
        assert_eq!(
            entity_token(
                &listener,
                10,
                EntityKind::Subscription,
                "/chatter",
                "std_msgs::msg::dds_::String_",
                STRING_HASH,
                Qos::DEFAULT_10
            ),
            format!(
                "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
                 std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
            )
        );
        let depth7 = Qos {
            depth: 7,
            ..Qos::DEFAULT_10
        };
        let t = talker("8b20917502ee955ac4476e0266340d5c", "talker", "/");
        assert!(
            entity_token(&t, 10, EntityKind::Publisher, "/chatter", "T", "H", depth7)
                .ends_with("/0/10/MP/%/%/talker/%chatter/T/H/::,7:,:,:,,")
        );
    }

    #[test]
    fn qos_leaves_rmw_zenohs_defaults_empty() {
        let best = Qos {
            reliability: Reliability::BestEffort,
            depth: DEFAULT_DEPTH,
        };
        assert_eq!(best.to_keyexpr(), "2::,:,:,:,,");
        let ns = talker("ab", "n", "/arm/left");
        assert_eq!(node_token(&ns), "@ros2_lv/2/ab/0/0/NN/%/%arm%left/n");
    }

    #[test]
    fn attachment_is_33_bytes_little_endian() {
        let a = Attachment {
            sequence: 0x0102,
            timestamp_ns: -2,
            gid: gid("x"),
        };
        let b = a.to_bytes();
        assert_eq!(&b[..9], &[2, 1, 0, 0, 0, 0, 0, 0, 0xfe]);
        assert_eq!(b[16], 16);
        assert_eq!(Attachment::from_bytes(&b), Some(a));
        assert_eq!(Attachment::from_bytes(&b[..32]), None);
        assert_ne!(gid("a"), gid("b"));
    }
}
