//! [`Counter`]: the one description of a statistics counter that every view derives from.
//!
//! A counter record ([`crate::BusCounters`], [`crate::JointCanCounters`], and the loop counters at the head of
//! [`crate::DaemonStats`]) is written down once, with the [`counter_record!`] macro or the [`counter!`] entries
//! of a table: the field, its name, the short label `jog status` prints and the one-line meaning. The struct's
//! field docs, its `FIELDS`/`COUNTERS` table and therefore rtd-log's `ros2msg` schema text, its CDR encoder and
//! decoder, and `jog status`'s text and JSON all come from that one entry, in that one order. A field added to a
//! record without its entry does not compile (the tables' lengths are pinned to the structs' sizes).
//!
//! What it does not do: decide which counters exist (that is [`crate::stats`]) or how any view formats them.

/// One `u64` counter of the record `T`: its name (the key in every view), label, meaning and accessors.
pub struct Counter<T> {
    /// The field's name: the `ros2msg` field, the JSON key.
    pub name: &'static str,
    /// A short label for text tables (`jog status`), e.g. `"error frames"`.
    pub label: &'static str,
    /// The counter's meaning in one line (the field's doc and the schema's comment).
    pub doc: &'static str,
    /// Shown in text tables even when zero; `false` for counters of one transport only, shown when non-zero.
    pub always: bool,
    /// Reads the counter.
    pub get: fn(&T) -> u64,
    /// Writes the counter.
    pub set: fn(&mut T, u64),
}

impl<T> Clone for Counter<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Counter<T> {}

impl<T> core::fmt::Debug for Counter<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Counter")
            .field("name", &self.name)
            .field("label", &self.label)
            .field("always", &self.always)
            .finish_non_exhaustive()
    }
}

/// Looks a counter up by name.
#[must_use]
pub fn find<T>(table: &'static [Counter<T>], name: &str) -> Option<&'static Counter<T>> {
    table.iter().find(|c| c.name == name)
}

/// One [`Counter`] entry of a table for a struct written by hand:
/// `counter!(DaemonStats, cycles, "cycles", "control cycles executed", always)`.
#[macro_export]
macro_rules! counter {
    ($ty:ty, $field:ident, $label:literal, $doc:literal, $shown:ident) => {
        $crate::counters::Counter::<$ty> {
            name: stringify!($field),
            label: $label,
            doc: $doc,
            always: $crate::__counter_shown!($shown),
            get: |s: &$ty| s.$field,
            set: |s: &mut $ty, v| s.$field = v,
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __counter_shown {
    (always) => {
        true
    };
    (when_nonzero) => {
        false
    };
}

/// A `#[repr(C)]` shared-memory record of `u64` counters with its `ZERO` and its `FIELDS` table, from one list
/// of `field: "label", "meaning", always | when_nonzero;` entries. Field order is the wire and recording order:
/// append new counters at the end.
#[macro_export]
macro_rules! counter_record {
    (
        $(#[$meta:meta])*
        $name:ident, $type_name:literal {
            $( $field:ident : $label:literal, $doc:literal, $shown:ident; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, iceoryx2::prelude::ZeroCopySend)]
        #[type_name($type_name)]
        #[repr(C)]
        pub struct $name {
            $( #[doc = $doc] pub $field: u64, )*
        }

        impl $name {
            /// All zero.
            pub const ZERO: Self = Self { $( $field: 0, )* };

            /// Every counter, in field (wire and recording) order.
            pub const FIELDS: &'static [$crate::counters::Counter<Self>] =
                &[ $( $crate::counter!($name, $field, $label, $doc, $shown), )* ];
        }

        const _: () = assert!(core::mem::size_of::<$name>() == 8 * $name::FIELDS.len());
    };
}
