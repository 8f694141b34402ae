//! Gives the shared library its SONAME, `libtalkinghead.so.<ABI>`, under which
//! scripts/install-lib.sh installs it: the ABI number is the major version, or `0.<minor>`
//! while the major version is 0 (where a minor release may break the ABI).

fn main() {
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_else(|_| "0".into());
    let minor = std::env::var("CARGO_PKG_VERSION_MINOR").unwrap_or_else(|_| "0".into());
    let abi = if major == "0" {
        format!("0.{minor}")
    } else {
        major
    };
    let target = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target == "linux" || target == "freebsd" || target == "android" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libtalkinghead.so.{abi}");
    }
    println!("cargo:rustc-env=TALKINGHEAD_SONAME=libtalkinghead.so.{abi}");
    println!("cargo:rerun-if-changed=build.rs");
}
