//! A small macro for the 8-bit fault sets ([`super::MotorFaults`], [`super::ResolverFaults`]).
//! Hand-rolled instead of the `bitflags` crate: two types, eight bits each, no extra dependency.

macro_rules! bit_set {
    (
        $(#[$meta:meta])*
        pub struct $name:ident;
        $( $(#[$fmeta:meta])* $flag:ident = $bit:expr, $label:literal; )+
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $name(u8);

        impl $name {
            $( $(#[$fmeta])* pub const $flag: $name = $name(1 << $bit); )+

            /// Every flag with its short name, in bit order.
            pub const NAMED: &'static [($name, &'static str)] = &[$( ($name::$flag, $label) ),+];

            /// No flag set.
            #[must_use]
            pub const fn empty() -> Self {
                $name(0)
            }

            /// The set from its wire byte (every bit has a meaning).
            #[must_use]
            pub const fn from_bits(bits: u8) -> Self {
                $name(bits)
            }

            /// The wire byte.
            #[must_use]
            pub const fn bits(self) -> u8 {
                self.0
            }

            /// Whether no flag is set.
            #[must_use]
            pub const fn is_empty(self) -> bool {
                self.0 == 0
            }

            /// Whether every flag of `other` is set in `self`.
            #[must_use]
            pub const fn contains(self, other: Self) -> bool {
                self.0 & other.0 == other.0
            }

            /// Whether any flag of `other` is set in `self`.
            #[must_use]
            pub const fn intersects(self, other: Self) -> bool {
                self.0 & other.0 != 0
            }

            /// Set the flags of `other`.
            pub fn insert(&mut self, other: Self) {
                self.0 |= other.0;
            }

            /// Clear the flags of `other`.
            pub fn remove(&mut self, other: Self) {
                self.0 &= !other.0;
            }
        }

        impl core::ops::BitOr for $name {
            type Output = $name;
            fn bitor(self, rhs: $name) -> $name {
                $name(self.0 | rhs.0)
            }
        }

        impl core::ops::BitOrAssign for $name {
            fn bitor_assign(&mut self, rhs: $name) {
                self.0 |= rhs.0;
            }
        }

        impl core::fmt::Debug for $name {
            /// `Name(A | B)` or `Name(empty)`.
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "{}({})", stringify!($name), self)
            }
        }

        impl core::fmt::Display for $name {
            /// The set flags' short names joined by `|`, or `empty`.
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                if self.is_empty() {
                    return f.write_str("empty");
                }
                let mut first = true;
                for (flag, label) in Self::NAMED {
                    if self.contains(*flag) {
                        if !first {
                            f.write_str(" | ")?;
                        }
                        f.write_str(label)?;
                        first = false;
                    }
                }
                Ok(())
            }
        }
    };
}

pub(crate) use bit_set;
