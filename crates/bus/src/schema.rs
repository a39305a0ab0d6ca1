//! A compile-time reading of ros2msg schema texts (the streams' own are generated from their
//! declarations: [`crate::Stream::schema_text`]).
//!
//! [`cdr_size`] and [`field_offset`] walk a schema text the way a CDR reader does (every
//! primitive aligned to its size from the body start, nested types spelled out after a line of
//! 80 `=`) and fail the build if any field would need padding; every sample type asserts its
//! `size_of` and each field's `offset_of` against them.

/// CDR body size of a schema's top-level message (bytes), evaluated at compile time when used in
/// a `const`. Panics (a build error in a `const`) if a field would need alignment padding, a type
/// is unknown, a nested type is not spelled out, or an array length is malformed.
pub const fn cdr_size(text: &str) -> usize {
    let t = text.as_bytes();
    layout(t, 0, section_end(t, 0), 0)
}

/// The end of the section starting at `start`: the start of the next `=` line, or the end.
const fn section_end(t: &[u8], start: usize) -> usize {
    let mut i = start;
    while i < t.len() {
        if t[i] == b'=' && (i == 0 || t[i - 1] == b'\n') {
            return i;
        }
        i += 1;
    }
    t.len()
}

/// Lays out the fields on lines `t[start..end]` from body offset `off`; returns the end offset.
const fn layout(t: &[u8], start: usize, end: usize, mut off: usize) -> usize {
    let mut i = start;
    while i < end {
        let eol = line_end(t, i, end);
        off = lay_line(t, i, eol, off);
        i = eol + 1;
    }
    off
}

/// Body offset (bytes) of the top-level field `name` of a schema text; panics (a build error in
/// a `const`) if there is none or the layout needs padding.
pub const fn field_offset(text: &str, name: &str) -> usize {
    let (t, want) = (text.as_bytes(), name.as_bytes());
    let end = section_end(t, 0);
    let (mut i, mut off) = (0, 0);
    while i < end {
        let eol = line_end(t, i, end);
        if eol > i && t[i] != b'#' {
            let sp = name_start(t, i, eol);
            if eq(t, sp + 1, eol, want) {
                return aligned_start(t, i, eol, off);
            }
        }
        off = lay_line(t, i, eol, off);
        i = eol + 1;
    }
    panic!("field not in the schema text");
}

/// The end of the line starting at `i` (its `\n`, or `end`).
const fn line_end(t: &[u8], i: usize, end: usize) -> usize {
    let mut eol = i;
    while eol < end && t[eol] != b'\n' {
        eol += 1;
    }
    eol
}

/// The space between a field line's type and its name.
const fn name_start(t: &[u8], i: usize, eol: usize) -> usize {
    let mut sp = i;
    while sp < eol && t[sp] != b' ' {
        sp += 1;
    }
    if sp == eol {
        panic!("schema line without a field name");
    }
    sp
}

/// Where the field on line `t[i..eol]` starts when laid out from `off`: `off` itself, since no
/// padding is allowed (a primitive must already be aligned, a nested type starts with its first
/// field).
const fn aligned_start(t: &[u8], i: usize, eol: usize, off: usize) -> usize {
    let sp = name_start(t, i, eol);
    let mut br = i;
    while br < sp && t[br] != b'[' {
        br += 1;
    }
    let size = primitive_size(t, i, br);
    if size > 0 && !off.is_multiple_of(size) {
        panic!("schema field needs padding: reorder the fields");
    }
    off
}

/// Lays out the field on line `t[i..eol]` (`<type>[<n>] <name>` or `<type> <name>`, or a blank
/// or comment line) from body offset `off`; returns the offset after it.
const fn lay_line(t: &[u8], i: usize, eol: usize, mut off: usize) -> usize {
    if eol == i || t[i] == b'#' {
        return off;
    }
    let sp = name_start(t, i, eol);
    let mut br = i;
    while br < sp && t[br] != b'[' {
        br += 1;
    }
    let count = if br < sp {
        if t[sp - 1] != b']' || sp - 1 == br + 1 {
            panic!("malformed array length in schema");
        }
        let mut n = 0;
        let mut k = br + 1;
        while k < sp - 1 {
            let d = t[k];
            if d < b'0' || d > b'9' {
                panic!("only fixed-size arrays are allowed in a bus schema");
            }
            n = n * 10 + (d - b'0') as usize;
            k += 1;
        }
        n
    } else {
        1
    };
    let size = primitive_size(t, i, br);
    let mut c = 0;
    while c < count {
        if size > 0 {
            if !off.is_multiple_of(size) {
                panic!("schema field needs padding: reorder the fields");
            }
            off += size;
        } else {
            let body = nested_section(t, i, br);
            off = layout(t, body, section_end(t, body), off);
        }
        c += 1;
    }
    off
}

/// Size of the primitive type named `t[s..e]`, or 0 if it is not a primitive.
const fn primitive_size(t: &[u8], s: usize, e: usize) -> usize {
    if eq(t, s, e, b"float64") || eq(t, s, e, b"int64") || eq(t, s, e, b"uint64") {
        8
    } else if eq(t, s, e, b"float32") || eq(t, s, e, b"int32") || eq(t, s, e, b"uint32") {
        4
    } else if eq(t, s, e, b"int16") || eq(t, s, e, b"uint16") {
        2
    } else if eq(t, s, e, b"bool")
        || eq(t, s, e, b"byte")
        || eq(t, s, e, b"char")
        || eq(t, s, e, b"int8")
        || eq(t, s, e, b"uint8")
    {
        1
    } else {
        0
    }
}

/// Start of the field lines of the nested type named `t[s..e]` (`pkg/Type`), after its
/// `MSG: pkg/msg/Type` or `MSG: pkg/Type` line.
const fn nested_section(t: &[u8], s: usize, e: usize) -> usize {
    let mut slash = s;
    while slash < e && t[slash] != b'/' {
        slash += 1;
    }
    if slash == e {
        panic!("unknown type in schema (neither primitive nor pkg/Type)");
    }
    let mut i = 0;
    while i + 5 < t.len() {
        if (i == 0 || t[i - 1] == b'\n') && eq(t, i, i + 5, b"MSG: ") {
            let n = i + 5;
            let mut eol = n;
            while eol < t.len() && t[eol] != b'\n' {
                eol += 1;
            }
            // "pkg/Type" or "pkg/msg/Type"
            let pkg = slash - s;
            let ty = e - slash - 1;
            let short = eol - n == e - s && eq_at(t, n, s, e - s);
            let long = eol - n == pkg + 5 + ty
                && eq_at(t, n, s, pkg + 1)
                && eq(t, n + pkg + 1, n + pkg + 5, b"msg/")
                && eq_at(t, n + pkg + 5, slash + 1, ty);
            if short || long {
                return eol + 1;
            }
            i = eol;
        }
        i += 1;
    }
    panic!("nested type is not spelled out in the schema");
}

/// Whether `t[s..e]` equals `lit`.
const fn eq(t: &[u8], s: usize, e: usize, lit: &[u8]) -> bool {
    if e < s || e - s != lit.len() || e > t.len() {
        return false;
    }
    let mut k = 0;
    while k < lit.len() {
        if t[s + k] != lit[k] {
            return false;
        }
        k += 1;
    }
    true
}

/// Whether `t[a..a + n]` equals `t[b..b + n]`.
const fn eq_at(t: &[u8], a: usize, b: usize, n: usize) -> bool {
    if a + n > t.len() || b + n > t.len() {
        return false;
    }
    let mut k = 0;
    while k < n {
        if t[a + k] != t[b + k] {
            return false;
        }
        k += 1;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_from_text() {
        assert_eq!(
            cdr_size("uint8 a\nuint8 b\nuint16 c\nuint32 d\nfloat64 e\n"),
            16
        );
        assert_eq!(cdr_size(crate::JointTarget::SCHEMA_TEXT), 376);
        assert_eq!(cdr_size(crate::Status::SCHEMA_TEXT), 56);
        let nested = concat!(
            "uint32 a\n",
            "pkg/Pair[2] p\n",
            "================================================================================\n",
            "MSG: pkg/msg/Pair\n",
            "uint32 x\n",
            "uint32 y\n"
        );
        assert_eq!(cdr_size(nested), 20);
    }

    #[test]
    fn offsets_from_text() {
        let text = "uint32 a\nuint32 b\nfloat64[2] c\nuint64 d\n";
        assert_eq!(field_offset(text, "a"), 0);
        assert_eq!(field_offset(text, "b"), 4);
        assert_eq!(field_offset(text, "c"), 8);
        assert_eq!(field_offset(text, "d"), 24);
        let t = crate::CableState::SCHEMA_TEXT;
        assert_eq!(field_offset(t, "publish_time"), 16);
        assert_eq!(field_offset(t, "faults"), 752);
    }

    #[test]
    #[should_panic(expected = "not in the schema")]
    fn an_absent_field_is_refused() {
        field_offset("uint32 a\n", "b");
    }

    #[test]
    #[should_panic(expected = "padding")]
    fn padding_is_refused() {
        cdr_size("uint32 a\nfloat64 b\n");
    }

    #[test]
    #[should_panic(expected = "not spelled out")]
    fn missing_nested_type_is_refused() {
        cdr_size("uint64 a\nbuiltin_interfaces/Time t\n");
    }

    #[test]
    fn separator_is_80_equals() {
        for text in crate::Stream::ALL.map(crate::Stream::schema_text) {
            let sep: Vec<&str> = text.lines().filter(|l| l.starts_with('=')).collect();
            assert_eq!(sep, vec!["=".repeat(80)]);
            assert!(text.contains("\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"));
        }
    }
}
