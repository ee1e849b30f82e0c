//! Generates the Rust message types from the `.msg` files, which stay the one source of truth.

#[path = "src/msgdef.rs"]
mod msgdef;

use msgdef::{parse_msg, schema_text, ArrayKind, BaseType, MsgDef};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let mut sources: Vec<(String, PathBuf)> = Vec::new();
    collect(&mut sources, "aeris_msgs", &root.join("msg"));
    let std_root = root.join("ros_std");
    let mut packages: Vec<_> = std::fs::read_dir(&std_root).unwrap().filter_map(Result::ok).collect();
    packages.sort_by_key(|e| e.file_name());
    for entry in packages {
        if entry.path().is_dir() {
            let pkg = entry.file_name().to_string_lossy().into_owned();
            collect(&mut sources, &pkg, &entry.path().join("msg"));
        }
    }
    println!("cargo:rerun-if-changed=src/msgdef.rs");

    let mut defs: Vec<MsgDef> = Vec::new();
    for (pkg, path) in &sources {
        println!("cargo:rerun-if-changed={}", path.display());
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(path).unwrap();
        match parse_msg(pkg, &name, &text) {
            Ok(def) => defs.push(def),
            Err(e) => panic!("{e}"),
        }
    }

    let lookup = |pkg: &str, name: &str| defs.iter().find(|d| d.package == pkg && d.name == name).cloned();
    let mut out = String::new();
    let mut pkgs: Vec<&str> = defs.iter().map(|d| d.package.as_str()).collect();
    pkgs.dedup();
    for pkg in pkgs {
        writeln!(out, "pub mod {pkg} {{ pub mod msg {{").unwrap();
        for def in defs.iter().filter(|d| d.package == pkg) {
            let schema = schema_text(def, &lookup).unwrap_or_else(|e| panic!("{e}"));
            emit(&mut out, def, &schema);
        }
        writeln!(out, "}} }}").unwrap();
    }
    writeln!(out, "/// Every definition the types were generated from: (package, name, .msg text).").unwrap();
    writeln!(out, "pub const DEFINITIONS: &[(&str, &str, &str)] = &[").unwrap();
    for def in &defs {
        writeln!(out, "    ({:?}, {:?}, {:?}),", def.package, def.name, def.text).unwrap();
    }
    writeln!(out, "];").unwrap();

    let dest = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("generated.rs");
    std::fs::write(dest, out).unwrap();
}

fn collect(sources: &mut Vec<(String, PathBuf)>, pkg: &str, dir: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "msg"))
        .collect();
    files.sort();
    sources.extend(files.into_iter().map(|p| (pkg.to_string(), p)));
}

fn rust_type(base: &BaseType) -> String {
    match base {
        BaseType::Primitive(p) => p.rust_name().to_string(),
        BaseType::Nested { package, name } => format!("crate::{package}::msg::{name}"),
    }
}

fn emit(out: &mut String, def: &MsgDef, schema: &str) {
    let doc: Vec<&str> =
        def.text.lines().take_while(|l| l.starts_with('#')).map(|l| l.trim_start_matches('#').trim()).collect();
    for line in doc {
        // The .msg comments are plain text: bare URLs become rustdoc autolinks.
        let words: Vec<String> =
            line.split(' ').map(|w| if w.starts_with("http") { format!("<{w}>") } else { w.to_string() }).collect();
        writeln!(out, "/// {}", words.join(" ")).unwrap();
    }
    writeln!(out, "#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]").unwrap();
    writeln!(out, "pub struct {} {{", def.name).unwrap();
    for field in &def.fields {
        let elem = rust_type(&field.ty.base);
        let ty = match field.ty.array {
            ArrayKind::Scalar => elem,
            ArrayKind::Unbounded | ArrayKind::Bounded(_) => format!("Vec<{elem}>"),
            ArrayKind::Fixed(n) => format!("[{elem}; {n}]"),
        };
        writeln!(out, "    /// `{} {}`", field.ty, field.name).unwrap();
        writeln!(out, "    pub r#{}: {ty},", field.name).unwrap();
    }
    writeln!(out, "}}").unwrap();
    writeln!(out, "impl {} {{", def.name).unwrap();
    for c in &def.constants {
        let ty = rust_type(&c.ty);
        let value = if ty == "String" { format!("{:?}", c.value) } else { c.value.clone() };
        let ty = if ty == "String" { "&'static str".to_string() } else { ty };
        writeln!(out, "    pub const {}: {ty} = {value};", c.name).unwrap();
    }
    writeln!(out, "}}").unwrap();
    let field_names: Vec<String> = def.fields.iter().map(|f| format!("{:?}", f.name)).collect();
    let field_types: Vec<String> = def.fields.iter().map(|f| format!("{:?}", f.ty.to_string())).collect();
    writeln!(out, "impl crate::RosMessage for {} {{", def.name).unwrap();
    writeln!(out, "    const PACKAGE: &'static str = {:?};", def.package).unwrap();
    writeln!(out, "    const NAME: &'static str = {:?};", def.name).unwrap();
    writeln!(out, "    const SCHEMA_TEXT: &'static str = {schema:?};").unwrap();
    writeln!(out, "    const FIELD_NAMES: &'static [&'static str] = &[{}];", field_names.join(", ")).unwrap();
    writeln!(out, "    const FIELD_TYPES: &'static [&'static str] = &[{}];", field_types.join(", ")).unwrap();
    writeln!(out, "}}").unwrap();
}
