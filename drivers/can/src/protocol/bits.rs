//! The 8-bit wire fault sets ([`super::MotorFaults`], [`super::ResolverFaults`]) on rtd-ipc-types' one
//! `bit_set!` definition; this wrapper only adds what a wire byte needs: `from_bits` (every bit of the byte is
//! named, so nothing is unknown), `Debug` as `Name(a | b)`, and the board texts' `empty` and ` | `.

macro_rules! bit_set {
    (
        $(#[$meta:meta])*
        pub struct $name:ident;
        $( $(#[$fmeta:meta])* $flag:ident = $bit:literal, $label:literal; )+
    ) => {
        rtd_ipc_types::bit_set! {
            $(#[$meta])*
            pub struct $name(u8) { none: "empty", separator: " | " }
            $( $(#[$fmeta])* $flag = $bit, $label; )+
        }

        impl $name {
            /// The set from its wire byte (every bit has a meaning).
            #[must_use]
            pub const fn from_bits(bits: u8) -> Self {
                Self::from_bits_retain(bits)
            }
        }

        impl core::fmt::Debug for $name {
            /// `Name(A | B)` or `Name(empty)`.
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "{}({})", stringify!($name), self)
            }
        }
    };
}

pub(crate) use bit_set;
