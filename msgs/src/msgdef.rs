//! A parser for the ROS 2 `.msg` interface language, as much of it as the AERIS messages and the standard
//! types they use need: primitive and nested fields, unbounded / bounded / fixed arrays, constants and
//! comments. The build script uses it to generate the Rust types, and the library exposes it so that tests
//! and the bag layer (schema text, type hashes) read the very same definitions.

use std::fmt;

/// One parsed `.msg` file.
#[derive(Debug, Clone, PartialEq)]
pub struct MsgDef {
    pub package: String,
    pub name: String,
    pub fields: Vec<Field>,
    pub constants: Vec<Constant>,
    /// The file's text as written, the way rosbag2 stores it in a schema.
    pub text: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub name: String,
    pub ty: FieldType,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    pub name: String,
    pub ty: BaseType,
    pub value: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FieldType {
    pub base: BaseType,
    pub array: ArrayKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayKind {
    Scalar,
    Unbounded,
    Bounded(usize),
    Fixed(usize),
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    Primitive(Primitive),
    /// A nested message, always package-qualified after parsing.
    Nested {
        package: String,
        name: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    Bool,
    Byte,
    Char,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
    String,
}

impl Primitive {
    pub fn from_msg_name(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Self::Bool,
            "byte" => Self::Byte,
            "char" => Self::Char,
            "int8" => Self::Int8,
            "uint8" => Self::UInt8,
            "int16" => Self::Int16,
            "uint16" => Self::UInt16,
            "int32" => Self::Int32,
            "uint32" => Self::UInt32,
            "int64" => Self::Int64,
            "uint64" => Self::UInt64,
            "float32" => Self::Float32,
            "float64" => Self::Float64,
            "string" => Self::String,
            _ => return None,
        })
    }

    pub fn msg_name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Byte => "byte",
            Self::Char => "char",
            Self::Int8 => "int8",
            Self::UInt8 => "uint8",
            Self::Int16 => "int16",
            Self::UInt16 => "uint16",
            Self::Int32 => "int32",
            Self::UInt32 => "uint32",
            Self::Int64 => "int64",
            Self::UInt64 => "uint64",
            Self::Float32 => "float32",
            Self::Float64 => "float64",
            Self::String => "string",
        }
    }

    pub fn rust_name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Byte | Self::Char | Self::UInt8 => "u8",
            Self::Int8 => "i8",
            Self::Int16 => "i16",
            Self::UInt16 => "u16",
            Self::Int32 => "i32",
            Self::UInt32 => "u32",
            Self::Int64 => "i64",
            Self::UInt64 => "u64",
            Self::Float32 => "f32",
            Self::Float64 => "f64",
            Self::String => "String",
        }
    }
}

impl fmt::Display for BaseType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BaseType::Primitive(p) => f.write_str(p.msg_name()),
            BaseType::Nested { package, name } => write!(f, "{package}/{name}"),
        }
    }
}

impl fmt::Display for FieldType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.base)?;
        match self.array {
            ArrayKind::Scalar => Ok(()),
            ArrayKind::Unbounded => f.write_str("[]"),
            ArrayKind::Bounded(n) => write!(f, "[<={n}]"),
            ArrayKind::Fixed(n) => write!(f, "[{n}]"),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

/// Parses the text of `package/msg/name.msg`.
pub fn parse_msg(package: &str, name: &str, text: &str) -> Result<MsgDef, ParseError> {
    let file = format!("{package}/msg/{name}.msg");
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let err = |message: String| ParseError { file: file.clone(), line: index + 1, message };
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let (type_token, rest) =
            line.split_once(char::is_whitespace).ok_or_else(|| err(format!("expected `TYPE NAME`, found `{line}`")))?;
        let rest = rest.trim();
        if let Some((constant_name, value)) = rest.split_once('=') {
            let ty = parse_base(package, type_token).map_err(err)?;
            if !matches!(ty, BaseType::Primitive(_)) {
                return Err(err(format!("constant `{}` must have a primitive type", constant_name.trim())));
            }
            constants.push(Constant { name: constant_name.trim().to_string(), ty, value: value.trim().to_string() });
            continue;
        }
        let field_name = rest.split_whitespace().next().unwrap_or("");
        if !is_field_name(field_name) {
            return Err(err(format!("`{field_name}` is not a valid field name")));
        }
        if rest.split_whitespace().nth(1).is_some() {
            return Err(err(format!("field `{field_name}`: default values are not supported")));
        }
        let ty = parse_field_type(package, type_token).map_err(err)?;
        fields.push(Field { name: field_name.to_string(), ty });
    }
    Ok(MsgDef { package: package.to_string(), name: name.to_string(), fields, constants, text: text.to_string() })
}

fn is_field_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_lowercase())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

fn parse_field_type(package: &str, token: &str) -> Result<FieldType, String> {
    let (base, array) = match token.find('[') {
        None => (token, ArrayKind::Scalar),
        Some(open) => {
            let inner =
                token[open + 1..].strip_suffix(']').ok_or_else(|| format!("unclosed array bracket in `{token}`"))?;
            let array = if inner.is_empty() {
                ArrayKind::Unbounded
            } else if let Some(bound) = inner.strip_prefix("<=") {
                ArrayKind::Bounded(bound.parse().map_err(|_| format!("bad array bound in `{token}`"))?)
            } else {
                ArrayKind::Fixed(inner.parse().map_err(|_| format!("bad array size in `{token}`"))?)
            };
            (&token[..open], array)
        }
    };
    Ok(FieldType { base: parse_base(package, base)?, array })
}

fn parse_base(package: &str, token: &str) -> Result<BaseType, String> {
    if let Some(p) = Primitive::from_msg_name(token) {
        return Ok(BaseType::Primitive(p));
    }
    if token.starts_with("string<=") || token.starts_with("wstring") {
        return Err(format!("type `{token}` is not supported"));
    }
    let (pkg, name) = match token.split('/').collect::<Vec<_>>().as_slice() {
        [name] => (package, *name),
        [pkg, name] => (*pkg, *name),
        [pkg, "msg", name] => (*pkg, *name),
        _ => return Err(format!("`{token}` is not a type name")),
    };
    if !name.chars().next().is_some_and(|c| c.is_ascii_uppercase()) {
        return Err(format!("`{token}` is neither a primitive type nor a message type"));
    }
    Ok(BaseType::Nested { package: pkg.to_string(), name: name.to_string() })
}

/// The rosbag2 `ros2msg` schema text of `top`: its own text, then each message it depends on (transitively,
/// each once, in the order first met), each after a line of 80 `=` and `MSG: pkg/Type`.
pub fn schema_text(top: &MsgDef, lookup: &dyn Fn(&str, &str) -> Option<MsgDef>) -> Result<String, String> {
    let mut out = top.text.clone();
    let mut seen: Vec<(String, String)> = Vec::new();
    let mut pending: Vec<(String, String)> = nested_types(top);
    pending.reverse();
    while let Some((pkg, name)) = pending.pop() {
        if seen.contains(&(pkg.clone(), name.clone())) {
            continue;
        }
        let dep = lookup(&pkg, &name).ok_or_else(|| format!("{}: unknown type {pkg}/{name}", top.name))?;
        if !out.ends_with('\n') {
            out.push('\n');
        }
        out.push_str(&"=".repeat(80));
        out.push_str(&format!("\nMSG: {pkg}/{name}\n"));
        out.push_str(&dep.text);
        let mut deps = nested_types(&dep);
        deps.reverse();
        pending.extend(deps);
        seen.push((pkg, name));
    }
    Ok(out)
}

/// The nested message types a definition's fields name, in field order.
pub fn nested_types(def: &MsgDef) -> Vec<(String, String)> {
    def.fields
        .iter()
        .filter_map(|f| match &f.ty.base {
            BaseType::Nested { package, name } => Some((package.clone(), name.clone())),
            BaseType::Primitive(_) => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_arrays_and_constants() {
        let def = parse_msg(
            "p",
            "T",
            "# c\nuint8 A=3 # x\nstd_msgs/Header header\nfloat32[] xs\nfloat64[4] fixed\nint32[<=5] b\nOther o\n",
        )
        .unwrap();
        assert_eq!(
            def.constants,
            vec![Constant { name: "A".into(), ty: BaseType::Primitive(Primitive::UInt8), value: "3".into() }]
        );
        let types: Vec<String> = def.fields.iter().map(|f| f.ty.to_string()).collect();
        assert_eq!(types, ["std_msgs/Header", "float32[]", "float64[4]", "int32[<=5]", "p/Other"]);
    }

    #[test]
    fn rejects_bad_lines_with_their_line_number() {
        let err = parse_msg("p", "T", "float32 ok\nfloat32 Bad\n").unwrap_err();
        assert_eq!(err.line, 2);
        assert!(err.to_string().contains("Bad"), "{err}");
        assert!(parse_msg("p", "T", "float32[x] a\n").is_err());
        assert!(parse_msg("p", "T", "lowercase_type a\n").is_err());
        assert!(parse_msg("p", "T", "float32\n").is_err());
    }
}
