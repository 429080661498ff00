//! The one list of a settings struct's real fields, as `dfmav_model::Params` has its own.

/// Declares `NAMES`, `to_array`, `from_array` and `map` of a struct whose fields are all reals,
/// from the one list of its fields in declaration order: the link's parameter hash, upload
/// records and parameter names, the cast to another precision and the firmware's build see
/// every field through them. A field added to the struct and not here does not compile
/// (`from_array` and `map` name every field). With `and` a list of fields that are not reals
/// (counts), it declares `REAL_NAMES`, `reals`, `with_reals` and `map` of the reals instead.
macro_rules! real_fields {
    ($ty:ident { $($name:ident),+ $(,)? }) => {
        impl<T: Copy> $ty<T> {
            /// Every field's name, in declaration order: the order of `to_array`.
            pub const NAMES: [&'static str; [$(stringify!($name)),+].len()] =
                [$(stringify!($name)),+];

            /// Every field, in declaration order (`NAMES`).
            #[must_use]
            pub fn to_array(&self) -> [T; [$(stringify!($name)),+].len()] {
                [$(self.$name),+]
            }

            /// The fields of `values`, in declaration order (`NAMES`).
            #[must_use]
            pub fn from_array(values: [T; [$(stringify!($name)),+].len()]) -> Self {
                let [$($name),+] = values;
                Self { $($name),+ }
            }

            /// Every field through `f` (a change of precision, say).
            #[must_use]
            pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> $ty<U> {
                $ty { $($name: f(self.$name)),+ }
            }
        }
    };
    ($ty:ident { $($name:ident),+ $(,)? } and { $($kept:ident),+ $(,)? }) => {
        impl<T: Copy> $ty<T> {
            /// Every real field's name, in declaration order: the order of `reals`.
            pub const REAL_NAMES: [&'static str; [$(stringify!($name)),+].len()] =
                [$(stringify!($name)),+];

            /// Every real field, in declaration order (`REAL_NAMES`).
            #[must_use]
            pub fn reals(&self) -> [T; [$(stringify!($name)),+].len()] {
                [$(self.$name),+]
            }

            /// These settings with the reals of `values`, in declaration order
            /// (`REAL_NAMES`); the other fields kept.
            #[must_use]
            pub fn with_reals(self, values: [T; [$(stringify!($name)),+].len()]) -> Self {
                let [$($name),+] = values;
                Self { $($name,)+ $($kept: self.$kept),+ }
            }

            /// Every real field through `f` (a change of precision, say), the others kept.
            #[must_use]
            pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> $ty<U> {
                $ty { $($name: f(self.$name),)+ $($kept: self.$kept),+ }
            }
        }
    };
}
