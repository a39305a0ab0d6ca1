//! The macro every stream is declared with, once: [`streams!`](crate::streams) in `samples.rs`.
//!
//! From one declaration per stream it generates the `#[repr(C)]` Pod sample with the common
//! header (`seq`, `stamp_ns`, `publish_time`) and the declared fields, its [`crate::Sample`]
//! impl, its ros2msg schema text, its [`crate::Field`] table, the [`crate::Stream`] enum with
//! every per-stream table, and [`crate::Decoded`]. The schema text is spelled from the same
//! tokens as the struct, so names, order and types agree by construction; the build then checks
//! that the layout the schema text describes (CDR: every primitive aligned to its size) puts
//! every field exactly where the struct has it, and that neither needs padding.

/// The ros2msg type of a field type written in a stream declaration.
macro_rules! ros_type {
    (u64) => {
        "uint64"
    };
    (u32) => {
        "uint32"
    };
    (i32) => {
        "int32"
    };
    (f64) => {
        "float64"
    };
    (Time) => {
        "builtin_interfaces/Time"
    };
    ([$t:tt; $n:literal]) => {
        concat!(ros_type!($t), "[", $n, "]")
    };
}

/// The [`crate::FieldType`] of a field type written in a stream declaration.
macro_rules! field_type {
    (u64) => {
        $crate::FieldType::U64
    };
    (u32) => {
        $crate::FieldType::U32
    };
    (i32) => {
        $crate::FieldType::I32
    };
    (f64) => {
        $crate::FieldType::F64
    };
    (Time) => {
        $crate::FieldType::Time
    };
    ([$t:tt; $n:literal]) => {
        field_type!($t)
    };
}

/// How many elements a field type written in a stream declaration has.
macro_rules! field_len {
    ([$t:tt; $n:literal]) => {
        $n
    };
    ($t:tt) => {
        1
    };
}

/// The [`crate::Elements`] named after a field's type (`as angles`, `as cables`, `as axes`, or
/// nothing for a single value).
macro_rules! elements {
    () => {
        $crate::Elements::One
    };
    (angles) => {
        $crate::Elements::Angles
    };
    (cables) => {
        $crate::Elements::Cables
    };
    (axes) => {
        $crate::Elements::Axes
    };
}

/// One stream's sample: the struct, its `Sample` impl, schema text, field table and the
/// build-time checks of its layout. Called by [`streams!`] with the header fields prepended.
macro_rules! sample {
    (
        $(#[doc = $doc:literal])*
        $name:ident($table:literal) {
            $(
                $(#[doc = $fdoc:literal])*
                $field:ident : $ty:tt $(as $el:ident)? in $unit:literal
            ),* $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Pod, Zeroable)]
        pub struct $name {
            $(
                $(#[doc = $fdoc])*
                pub $field: $ty,
            )*
        }

        // SAFETY: the sample is `#[repr(C)]` and `Pod`: plain bytes, no pointers, no padding,
        // so it is valid in any process that maps it. The type name is what iceoryx2 compares
        // when a publisher and a subscriber meet.
        unsafe impl ZeroCopySend for $name {
            unsafe fn type_name() -> &'static str {
                concat!("cablearm/", stringify!($name))
            }
        }

        impl $name {
            /// The ros2msg schema text: the fields in order, then each nested type after a
            /// line of 80 `=` and a `MSG: pkg/msg/Type` line.
            pub const SCHEMA_TEXT: &'static str = concat!(
                $(ros_type!($ty), " ", stringify!($field), "\n",)*
                "================================================================================\n",
                "MSG: builtin_interfaces/Time\n",
                "int32 sec\n",
                "uint32 nanosec\n"
            );

            /// Every field, in order.
            pub const FIELDS: &'static [$crate::Field] = &[$(
                $crate::Field {
                    name: stringify!($field),
                    ty: field_type!($ty),
                    elements: elements!($($el)?),
                    unit: $unit,
                    offset: core::mem::offset_of!($name, $field),
                    doc: concat!($($fdoc, "\n",)*),
                },
            )*];
        }

        impl Sample for $name {
            const STREAM: Stream = Stream::$name;
            fn seq(&self) -> u64 {
                self.seq
            }
            fn stamp_ns(&self) -> u64 {
                self.stamp_ns
            }
            fn publish_time(&self) -> Time {
                self.publish_time
            }
            fn set_header(&mut self, seq: u64, publish_time: Time) {
                self.seq = seq;
                self.publish_time = publish_time;
            }
        }

        const _: () = {
            assert!(core::mem::align_of::<$name>() == 8);
            assert!(
                size_of::<$name>() == schema::cdr_size($name::SCHEMA_TEXT),
                "sample size differs from the CDR body its schema text describes"
            );
            $(
                assert!(
                    schema::field_offset($name::SCHEMA_TEXT, stringify!($field))
                        == core::mem::offset_of!($name, $field),
                    "a field sits elsewhere in the struct than in the CDR body"
                );
                assert!(
                    field_len!($ty) == elements!($($el)?).len(),
                    "an array's length differs from what its element names say"
                );
            )*
        };
    };
}

/// Declares every stream once; see `samples.rs` for the declaration and the module docs for
/// what it generates. Each stream: doc comment, `Name("table")` (the topic is `/arm/table`),
/// then its fields after the header, each `name: type [as angles|cables|axes] in "unit"`.
macro_rules! streams {
    ($(
        $(#[doc = $doc:literal])*
        $name:ident($table:literal) { $($body:tt)* }
    )*) => {
        $(
            sample! {
                $(#[doc = $doc])*
                $name($table) {
                    /// Sequence number of this sample on its publisher, from 0 (set by
                    /// [`crate::Publisher`]).
                    seq: u64 in "",
                    /// Mission time since start (ns).
                    stamp_ns: u64 in "ns",
                    /// Wall-clock time the sample was sent, for latency (set by
                    /// [`crate::Publisher`]).
                    publish_time: Time in "",
                    $($body)*
                }
            }
        )*

        /// The streams on the bus, in pipeline order.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Stream {
            $(
                #[doc = concat!("`/arm/", $table, "` ([`", stringify!($name), "`]).")]
                $name,
            )*
        }

        impl Stream {
            /// All streams, in pipeline order.
            pub const ALL: [Stream; Stream::COUNT] = [$(Stream::$name),*];

            /// How many streams there are.
            pub const COUNT: usize = [$(stringify!($name)),*].len();

            /// The position of the stream in [`Stream::ALL`], for tables with a slot per stream
            /// ([`crate::PerStream`]).
            pub const fn index(self) -> usize {
                self as usize
            }

            /// The topic, also the iceoryx2 service name and the MCAP channel topic (e.g.
            /// `/arm/joint_target`).
            pub const fn topic(self) -> &'static str {
                match self {
                    $(Stream::$name => concat!("/arm/", $table),)*
                }
            }

            /// The short name: the topic without `/arm/` (e.g. `joint_target`), also the base
            /// name of its exported table.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Stream::$name => $table,)*
                }
            }

            /// The ros2msg schema name (e.g. `cablearm/msg/JointTarget`).
            pub const fn schema_name(self) -> &'static str {
                match self {
                    $(Stream::$name => concat!("cablearm/msg/", stringify!($name)),)*
                }
            }

            /// The ros2msg schema text: top-level fields first, then each nested type after a
            /// line of 80 `=` and a `MSG: pkg/msg/Type` line.
            pub const fn schema_text(self) -> &'static str {
                match self {
                    $(Stream::$name => $name::SCHEMA_TEXT,)*
                }
            }

            /// The fields of its sample, in order, header included.
            pub const fn fields(self) -> &'static [$crate::Field] {
                match self {
                    $(Stream::$name => $name::FIELDS,)*
                }
            }

            /// Size of one sample, which is also its CDR body (bytes).
            pub const fn size(self) -> usize {
                match self {
                    $(Stream::$name => size_of::<$name>(),)*
                }
            }
        }

        $(
            impl $crate::AnyPublisher for $crate::Publisher<$name> {
                fn send_any(&mut self, sample: &Decoded) -> Result<u64, $crate::BusError> {
                    match sample {
                        Decoded::$name(s) => self.send(s),
                        other => Err($crate::BusError::WrongStream {
                            type_name: core::any::type_name::<$name>(),
                            expected: Stream::$name,
                            asked: other.stream(),
                        }),
                    }
                }
                fn relay_any(&mut self, sample: &Decoded) -> Result<u64, $crate::BusError> {
                    match sample {
                        Decoded::$name(s) => self.relay(s),
                        other => Err($crate::BusError::WrongStream {
                            type_name: core::any::type_name::<$name>(),
                            expected: Stream::$name,
                            asked: other.stream(),
                        }),
                    }
                }
                fn id(&self) -> u128 {
                    $crate::Publisher::id(self)
                }
            }
        )*

        $(
            impl From<$name> for Decoded {
                fn from(s: $name) -> Decoded {
                    Decoded::$name(s)
                }
            }
        )*

        impl $crate::Bus {
            /// An observer of every stream ([`crate::Bus::observer_with_buffer`], `buffer`
            /// samples each), to take every stream alike: a monitor, a recorder, a bridge.
            pub fn observe_all(
                &self,
                buffer: usize,
            ) -> Result<$crate::PerStream<Box<dyn $crate::AnyReader>>, $crate::BusError> {
                Ok($crate::PerStream::new([$(
                    Box::new(self.observer_with_buffer::<$name>(Stream::$name, buffer)?)
                        as Box<dyn $crate::AnyReader>,
                )*]))
            }

            /// An observer of one stream ([`crate::Bus::observer_with_buffer`]), whatever its
            /// sample type: for tools that take any stream by name (`cablearm topic`).
            pub fn observe(
                &self,
                stream: Stream,
                buffer: usize,
            ) -> Result<Box<dyn $crate::AnyReader>, $crate::BusError> {
                Ok(match stream {
                    $(Stream::$name => Box::new(self.observer_with_buffer::<$name>(stream, buffer)?),)*
                })
            }

            /// A publisher of one stream, whatever its sample type: for tools that publish
            /// recorded samples of any stream (`cablearm play`).
            pub fn publisher_any(
                &self,
                stream: Stream,
            ) -> Result<Box<dyn $crate::AnyPublisher>, $crate::BusError> {
                Ok(match stream {
                    $(Stream::$name => Box::new(self.publisher::<$name>(stream)?),)*
                })
            }

            /// The nodes of `stream`'s publishers, in the order the stream lists them.
            pub(crate) fn publisher_nodes(
                &self,
                stream: Stream,
            ) -> Result<Vec<iceoryx2::identifiers::UniqueNodeId>, $crate::BusError> {
                match stream {
                    $(Stream::$name => self.publisher_nodes_of::<$name>(stream),)*
                }
            }

            /// One publisher per stream that never publishes, to count each stream's readers
            /// (e.g. to wait until a process has subscribed).
            pub fn reader_probes(&self) -> Result<$crate::ReaderProbes, $crate::BusError> {
                Ok($crate::ReaderProbes($crate::PerStream::new([$(
                    Box::new(self.publisher::<$name>(Stream::$name)?)
                        as Box<dyn $crate::CountsReaders>,
                )*])))
            }
        }

        /// A sample of any stream, decoded from its CDR payload (SI units, as on the bus).
        #[derive(Debug, Clone, Copy)]
        // One lives on the stack per message; boxing the large variants would allocate per
        // message.
        #[allow(clippy::large_enum_variant)]
        pub enum Decoded {
            $(
                #[doc = concat!("`/arm/", $table, "`.")]
                $name($name),
            )*
        }

        impl Decoded {
            /// Decodes the CDR payload of a message of `stream` ([`crate::decode`]:
            /// little-endian CDR, exactly the sample's size).
            pub fn decode(stream: Stream, payload: &[u8]) -> Result<Decoded, $crate::BusError> {
                Ok(match stream {
                    $(Stream::$name => Decoded::$name($crate::decode(payload)?),)*
                })
            }

            /// A sample of `stream` with every field zero.
            pub fn zeroed(stream: Stream) -> Decoded {
                match stream {
                    $(Stream::$name => Decoded::$name(Zeroable::zeroed()),)*
                }
            }

            /// The stream it came on.
            pub const fn stream(&self) -> Stream {
                match self {
                    $(Decoded::$name(_) => Stream::$name,)*
                }
            }

            /// The sample's `seq` (per publisher, from 0).
            pub const fn seq(&self) -> u64 {
                match self {
                    $(Decoded::$name(s) => s.seq,)*
                }
            }

            /// The sample's mission time since start (ns).
            pub const fn stamp_ns(&self) -> u64 {
                match self {
                    $(Decoded::$name(s) => s.stamp_ns,)*
                }
            }

            /// The sample's wall-clock publish time.
            pub const fn publish_time(&self) -> Time {
                match self {
                    $(Decoded::$name(s) => s.publish_time,)*
                }
            }

            /// The sample's bytes (its CDR body), to read with its stream's
            /// [`crate::Field`]s.
            pub fn bytes(&self) -> &[u8] {
                match self {
                    $(Decoded::$name(s) => bytemuck::bytes_of(s),)*
                }
            }
        }
    };
}
