//! The log's channels as data: one entry per channel gives its topic and its message type; the
//! schema and the message encoding come from the type (`foxglove::Encode`). Adding a channel is
//! one entry plus its type, and every `match` on [`Channel`] fails to compile until it is
//! handled.

use foxglove::Encode;
use foxglove::messages::{FrameTransform, SceneUpdate};

use super::messages::{Estimate, Event, Link, State, Supervisor};

/// A channel and the type of its messages, for writes the compiler checks.
#[derive(Debug)]
pub struct Typed<M> {
    /// The channel.
    pub channel: Channel,
    marker: core::marker::PhantomData<fn(&M)>,
}

impl<M> Clone for Typed<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Typed<M> {}

macro_rules! channels {
    ($( $(#[$doc:meta])* $variant:ident, $constant:ident: $topic:literal => $message:ty, $decimated:literal; )*) => {
        /// A channel of the log.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Channel {
            $( $(#[$doc])* $variant, )*
        }

        impl Channel {
            /// Every channel, in the order they are added to a log.
            pub const ALL: [Channel; [$( Channel::$variant ),*].len()] = [$( Channel::$variant ),*];

            /// The topic.
            #[must_use]
            pub const fn topic(self) -> &'static str {
                match self {
                    $( Self::$variant => $topic, )*
                }
            }

            /// The schema, derived from the message type.
            #[must_use]
            pub fn schema(self) -> Option<foxglove::Schema> {
                match self {
                    $( Self::$variant => <$message as Encode>::get_schema(), )*
                }
            }

            /// The message encoding (`protobuf`).
            #[must_use]
            pub fn message_encoding(self) -> String {
                match self {
                    $( Self::$variant => <$message as Encode>::get_message_encoding(), )*
                }
            }

            /// `true` when the channel is decimated for display (`run.view_every`,
            /// `run.status_every`, `run.scene_every`): every other channel is complete.
            #[must_use]
            pub const fn decimated(self) -> bool {
                match self {
                    $( Self::$variant => $decimated, )*
                }
            }

            /// The position in [`Channel::ALL`].
            #[must_use]
            pub const fn index(self) -> usize {
                self as usize
            }
        }

        $(
            #[doc = concat!("`", $topic, "` with its message type.")]
            pub const $constant: Typed<$message> = Typed {
                channel: Channel::$variant,
                marker: core::marker::PhantomData,
            };
        )*
    };
}

channels! {
    /// `/dfmav/state` ([`State`]): every controller tick (`run.log_every`, default 1).
    State, STATE: "/dfmav/state" => State, false;
    /// `/dfmav/supervisor` ([`Supervisor`]): the supervisor's status.
    Supervisor, SUPERVISOR: "/dfmav/supervisor" => Supervisor, true;
    /// `/dfmav/events` ([`Event`]): impacts, rests, releases, mode switches, phase changes,
    /// faults, the termination. Exact and complete.
    Events, EVENTS: "/dfmav/events" => Event, false;
    /// `/tf` (`foxglove.FrameTransform`), world -> body, for the 3D view.
    Tf, TF: "/tf" => FrameTransform, true;
    /// `/scene/vehicle` (`foxglove.SceneUpdate`): the vehicle, frame-locked to `body`.
    SceneVehicle, SCENE_VEHICLE: "/scene/vehicle" => SceneUpdate, true;
    /// `/scene/wall` (`foxglove.SceneUpdate`): the wall, once.
    SceneWall, SCENE_WALL: "/scene/wall" => SceneUpdate, false;
    /// `/dfmav/link` ([`Link`]): what a HIL link dropped or repeated (retries, corrupted and
    /// stale frames). Empty in process and on a clean link.
    Link, LINK: "/dfmav/link" => Link, false;
    /// `/dfmav/estimate` ([`Estimate`]): what the flight computer's estimator made of its
    /// sensors, beside every `/dfmav/state` of a run that estimates (`[sensors] kind = "imu"`);
    /// empty otherwise.
    Estimate, ESTIMATE: "/dfmav/estimate" => Estimate, false;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_channel_has_a_protobuf_schema_and_a_unique_topic() {
        for (k, channel) in Channel::ALL.iter().enumerate() {
            assert_eq!(channel.index(), k);
            let schema = channel.schema().expect("a schema");
            assert_eq!(schema.encoding, "protobuf");
            assert_eq!(channel.message_encoding(), "protobuf");
            assert!(
                Channel::ALL[k + 1..]
                    .iter()
                    .all(|c| c.topic() != channel.topic())
            );
        }
        assert_eq!(
            Channel::Tf.schema().unwrap().name,
            "foxglove.FrameTransform"
        );
        assert_eq!(Channel::State.schema().unwrap().name, "state.State");
    }
}
