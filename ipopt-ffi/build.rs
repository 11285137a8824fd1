//! Finds Ipopt with pkg-config and generates bindings for its C interface.
use std::{env, path::PathBuf};

fn main() {
    let lib = match pkg_config::Config::new()
        .atleast_version("3.11")
        .probe("ipopt")
    {
        Ok(lib) => lib,
        Err(e) => {
            eprintln!("ipopt-ffi: Ipopt not found with pkg-config ({e}).\n  On Debian: apt-get install coinor-libipopt-dev liblapack-dev libblas-dev pkg-config");
            std::process::exit(1);
        }
    };
    // Ipopt 3.11 ships HSLLoader.h, whose LSL_setMA27 lets a program plug in
    // its own MA27 routines (our KKT solver); 3.14 loads them from a library
    // named by the `hsllib` option instead.
    // IPOPT_FFI_NO_LSL=1 builds the 3.14 path here (no LSL_setMA27).
    println!("cargo::rerun-if-env-changed=IPOPT_FFI_NO_LSL");
    let lsl = env::var_os("IPOPT_FFI_NO_LSL").is_none()
        && lib
            .include_paths
            .iter()
            .any(|d| d.join("HSLLoader.h").exists());
    println!("cargo::rustc-check-cfg=cfg(ipopt_lsl)");
    let mut header = String::from("#include <IpStdCInterface.h>\n");
    if lsl {
        println!("cargo::rustc-cfg=ipopt_lsl");
        header.push_str("#include <HSLLoader.h>\n");
    }
    let mut builder = bindgen::Builder::default()
        .header_contents("wrapper.h", &header)
        .allowlist_function("CreateIpoptProblem|FreeIpoptProblem|AddIpopt.*Option|OpenIpoptOutputFile|SetIntermediateCallback|IpoptSolve|LSL_setMA27")
        .allowlist_type("ApplicationReturnStatus|Bool|Number|Index|Int|ipfint")
        // Integer constants, not a Rust enum: a value Ipopt adds (3.14 has
        // more) must not be undefined behaviour.
        .constified_enum_module("ApplicationReturnStatus")
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()));
    for dir in &lib.include_paths {
        builder = builder.clang_arg(format!("-I{}", dir.display()));
    }
    for (k, v) in &lib.defines {
        builder = builder.clang_arg(match v {
            Some(v) => format!("-D{k}={v}"),
            None => format!("-D{k}"),
        });
    }
    let bindings = match builder.generate() {
        Ok(b) => b,
        Err(e) => {
            eprintln!(
                "ipopt-ffi: bindgen failed on IpStdCInterface.h: {e} (is libclang-dev installed?)"
            );
            std::process::exit(1);
        }
    };
    let out = PathBuf::from(env::var("OUT_DIR").unwrap_or_else(|_| ".".into())).join("bindings.rs");
    if let Err(e) = bindings.write_to_file(&out) {
        eprintln!("ipopt-ffi: cannot write {}: {e}", out.display());
        std::process::exit(1);
    }
}
