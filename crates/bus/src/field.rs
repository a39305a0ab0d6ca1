//! What a sample is made of, as data: one [`Field`] per field of a stream's sample, in
//! declaration order, so tools that handle every stream alike (export, display, replay) walk a
//! sample by its declaration instead of naming its fields by hand.
//!
//! [`crate::Stream::fields`] gives a stream's table; [`Field::get`] reads one element out of a
//! sample's bytes (the CDR body, which is the sample itself).

use crate::Time;

/// The type of a field's elements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FieldType {
    /// `u64` (ros2msg `uint64`).
    U64,
    /// `u32` (ros2msg `uint32`).
    U32,
    /// `i32` (ros2msg `int32`).
    I32,
    /// `f64` (ros2msg `float64`).
    F64,
    /// A wall-clock [`Time`] (ros2msg `builtin_interfaces/Time`: `int32 sec`, `uint32 nanosec`).
    Time,
}

impl FieldType {
    /// Bytes of one element.
    pub const fn size(self) -> usize {
        match self {
            FieldType::U64 | FieldType::F64 | FieldType::Time => 8,
            FieldType::U32 | FieldType::I32 => 4,
        }
    }
}

/// How the elements of an array field are named, after the model's conventions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Elements {
    /// A single value.
    One,
    /// One per joint angle, α1, ψ1, …, α10, ψ10: `Theta1` … `Theta20`.
    Angles,
    /// One per cable: `DeltaL1` … `DeltaL30`.
    Cables,
    /// A vector in the world frame: `x`, `y`, `z`.
    Axes,
}

impl Elements {
    /// How many elements a field of this kind has.
    pub const fn len(self) -> usize {
        match self {
            Elements::One => 1,
            Elements::Angles => kinematics::ANGLES,
            Elements::Cables => kinematics::CABLES,
            Elements::Axes => 3,
        }
    }

    /// Whether a field of this kind has no elements (never: every kind has at least one).
    pub const fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// The name of element `i` (0-based), e.g. `Theta3`, `DeltaL30`, `z`; empty for
    /// [`Elements::One`].
    pub fn name(self, i: usize) -> String {
        match self {
            Elements::One => String::new(),
            Elements::Angles => kinematics::angle_name(i),
            Elements::Cables => kinematics::cable_name(i),
            Elements::Axes => ["x", "y", "z"].get(i).unwrap_or(&"?").to_string(),
        }
    }
}

/// One value read out of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A `u64`.
    U64(u64),
    /// A `u32`.
    U32(u32),
    /// An `i32`.
    I32(i32),
    /// An `f64`.
    F64(f64),
    /// A wall-clock time.
    Time(Time),
}

/// One field of a sample, as its stream declares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its name in the struct and in the ros2msg schema, e.g. `tip_target`.
    pub name: &'static str,
    /// The type of its elements.
    pub ty: FieldType,
    /// How its elements are named (and so how many there are).
    pub elements: Elements,
    /// The unit of its values (`ns`, `rad`, `m/s`, `N`, …), empty for counts, codes, bits and
    /// values whose unit depends on the sample (`Status::value`).
    pub unit: &'static str,
    /// Where it starts in the sample (bytes), which is also its place in the CDR body.
    pub offset: usize,
    /// What it is, the first line of its doc comment.
    pub doc: &'static str,
}

impl Field {
    /// How many elements it has (1 for a single value).
    pub const fn len(&self) -> usize {
        self.elements.len()
    }

    /// Whether it has no elements (never).
    pub const fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// Bytes it takes in the sample.
    pub const fn size(&self) -> usize {
        self.ty.size() * self.len()
    }

    /// The display and column name of element `i`: the field's name, then `_` and the
    /// element's name for arrays (e.g. `q_Theta1`, `tip_x`).
    pub fn element_name(&self, i: usize) -> String {
        match self.elements {
            Elements::One => self.name.to_string(),
            e => format!("{}_{}", self.name, e.name(i)),
        }
    }

    /// Element `i` of this field in `sample`, the bytes of a sample of its stream; `None` if
    /// `i` or the bytes are too short.
    pub fn get(&self, sample: &[u8], i: usize) -> Option<Value> {
        if i >= self.len() {
            return None;
        }
        let at = self.offset + i * self.ty.size();
        let b = sample.get(at..at + self.ty.size())?;
        let b4 = |k: usize| [b[k], b[k + 1], b[k + 2], b[k + 3]];
        let b8 = || [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        Some(match self.ty {
            FieldType::U64 => Value::U64(u64::from_le_bytes(b8())),
            FieldType::F64 => Value::F64(f64::from_le_bytes(b8())),
            FieldType::U32 => Value::U32(u32::from_le_bytes(b4(0))),
            FieldType::I32 => Value::I32(i32::from_le_bytes(b4(0))),
            FieldType::Time => Value::Time(Time {
                sec: i32::from_le_bytes(b4(0)),
                nanosec: u32::from_le_bytes(b4(4)),
            }),
        })
    }
}
