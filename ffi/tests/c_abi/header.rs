//! The generated header: current, compiling as C and C++, `_INIT` macros against the Rust defaults.

use super::*;

/// The fields of a struct `name` in the header, as C expressions below `prefix` (`render.width`
/// for the render options inside the dump options).
fn header_fields(header: &str, name: &str, prefix: &str) -> Vec<String> {
    let start = header
        .find(&format!("typedef struct {name} {{"))
        .unwrap_or_else(|| panic!("no struct {name}"));
    let body = &header[start..];
    let body = &body[..body.find(&format!("}} {name};")).unwrap()];
    let mut fields = Vec::new();
    for line in body.lines().skip(1).map(str::trim) {
        let Some(decl) = line.strip_suffix(';') else {
            continue;
        };
        let mut words: Vec<&str> = decl.split_whitespace().collect();
        let field = words.pop().unwrap().trim_start_matches('*');
        match words
            .iter()
            .find(|w| w.starts_with("th_") && w.ends_with("_options"))
        {
            Some(inner) => {
                fields.extend(header_fields(header, inner, &format!("{prefix}{field}.")))
            }
            None => fields.push(format!("{prefix}{field}")),
        }
    }
    fields
}

/// The bytes of `o` (a plain `repr(C)` options struct).
fn bytes_of<T: talkinghead_ffi::args::Options>(o: &T) -> Vec<u8> {
    // SAFETY: `o` is a whole `T`; only the ranges of its fields are compared below (never
    // its padding).
    unsafe { std::slice::from_raw_parts(std::ptr::from_ref(o).cast::<u8>(), size_of::<T>()) }
        .to_vec()
}

/// Each `TH_…_OPTIONS_INIT` macro gives, field by field (every field the header declares,
/// nested ones too), the bytes of the library's own defaults (`Options::defaults()`, which
/// `render::tests` checks against `RenderSettings::default()`), at the same offsets, in a
/// struct of the same size; and the header's inline `th_…_options_default()` equals it.
#[test]
fn init_macros_match_the_rust_defaults() {
    use talkinghead_ffi::args::Options;
    use talkinghead_ffi::{head::th_head_options, render};
    let header = std::fs::read_to_string(root().join("include/talkinghead.h")).unwrap();
    let mut c = String::from(
        "#include <stdio.h>\n#include \"talkinghead.h\"\n\
         static void bytes(const char *name, size_t offset, const void *p, size_t n) {\n\
         \x20 size_t k;\n  printf(\"%s %zu\", name, offset);\n\
         \x20 for (k = 0; k < n; k++) printf(\" %02x\", ((const unsigned char *)p)[k]);\n\
         \x20 printf(\"\\n\");\n}\n\
         int main(void) {\n  int bad = 0;\n",
    );
    let rust = [
        ("head", bytes_of(&th_head_options::defaults())),
        ("render", bytes_of(&render::th_render_options::defaults())),
        ("dump", bytes_of(&render::th_dump_options::defaults())),
    ];
    let mut expected = Vec::new();
    for (s, _) in &rust {
        let ty = format!("th_{s}_options");
        let macro_ = format!("TH_{}_OPTIONS_INIT", s.to_uppercase());
        c.push_str(&format!(
            "  {{\n    {ty} a = {macro_};\n    {ty} b = {ty}_default();\n    printf(\"{ty} size %zu\\n\", sizeof a);\n"
        ));
        for f in header_fields(&header, &ty, "") {
            c.push_str(&format!(
                "    bytes(\"{ty}.{f}\", offsetof({ty}, {f}), &a.{f}, sizeof a.{f});\n    if (a.{f} != b.{f}) {{ printf(\"{ty}.{f} differs from {ty}_default()\\n\"); bad++; }}\n"
            ));
            expected.push((ty.clone(), f));
        }
        c.push_str("  }\n");
    }
    c.push_str("  return bad != 0;\n}\n");
    // 5 head fields, 9 render fields, and the dump's 7 besides its render's 9.
    assert_eq!(expected.len(), 5 + 9 + (7 + 9), "{c}");
    let dir = tmp("init-macros");
    let src = dir.join("init.c");
    std::fs::write(&src, &c).unwrap();
    let exe = build(&[src], &dir, "init", Mode::Plain);
    let out = exec(&exe, &[], Mode::Plain);
    for (s, bytes) in &rust {
        let ty = format!("th_{s}_options");
        assert!(
            out.contains(&format!("{ty} size {}\n", bytes.len())),
            "{ty}: {out}"
        );
    }
    let mut compared = 0;
    for line in out.lines().filter(|l| l.contains(".")) {
        let mut words = line.split_whitespace();
        let name = words.next().unwrap();
        let offset: usize = words.next().unwrap().parse().unwrap();
        let c_bytes: Vec<u8> = words.map(|w| u8::from_str_radix(w, 16).unwrap()).collect();
        let s = name.trim_start_matches("th_").split('_').next().unwrap();
        let rust_bytes = &rust.iter().find(|(r, _)| *r == s).unwrap().1;
        assert_eq!(
            c_bytes,
            rust_bytes[offset..offset + c_bytes.len()],
            "{name} at offset {offset}: the macro's bytes are not the Rust default's"
        );
        compared += 1;
    }
    assert_eq!(compared, expected.len(), "{out}");
}

fn generated_header() -> String {
    let crate_dir = root().join("ffi");
    let mut config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    // The status enum comes from the one table in ffi/src/status.rs.
    let before = config.after_includes.take().unwrap_or_default();
    config.after_includes = Some(format!(
        "{before}\n{}",
        talkinghead_ffi::status::header_enum()
    ));
    let mut out = Vec::new();
    cbindgen::Builder::new()
        .with_crate(&crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen failed")
        .write(&mut out);
    // Every call that returns a status is TH_MUST_USE.
    String::from_utf8(out)
        .unwrap()
        .replace("\nth_status th_", "\nTH_MUST_USE\nth_status th_")
}

#[test]
fn header_is_current() {
    let path = root().join("include/talkinghead.h");
    let generated = generated_header();
    if std::env::var_os("TALKINGHEAD_WRITE_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/talkinghead.h is stale: run scripts/gen-header.sh and commit it"
    );
}

#[test]
fn header_compiles_as_c99_c11_cpp11_cpp17() {
    let dir = tmp("header");
    // Included twice: the macros and inline functions after the include guard have guards too.
    let body = r#"
#include "talkinghead.h"
#include "talkinghead.h"
int th_header_check(void);
int th_header_check(void) {
  th_head_options h = TH_HEAD_OPTIONS_INIT;
  th_render_options r = TH_RENDER_OPTIONS_INIT;
  th_dump_options d = th_dump_options_default();
  th_status s = TH_STATUS_OK;
  return (int)(h.struct_size + r.struct_size + d.struct_size) + (int)s + TH_ABI_VERSION + TH_VIEW_XRAY;
}
"#;
    let c = dir.join("check.c");
    std::fs::write(&c, body).unwrap();
    let cpp = dir.join("check.cpp");
    std::fs::write(&cpp, format!("#include \"talkinghead.hpp\"\n{body}")).unwrap();
    for (compiler, std_, file) in [
        ("cc", "-std=c99", &c),
        ("cc", "-std=c11", &c),
        ("c++", "-std=c++11", &cpp),
        ("c++", "-std=c++17", &cpp),
    ] {
        run(Command::new(compiler)
            .args([
                std_,
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-fsyntax-only",
                "-I",
            ])
            .arg(root().join("include"))
            .arg(file));
    }
}
