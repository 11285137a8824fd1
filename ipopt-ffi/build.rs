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
    let mut builder = bindgen::Builder::default()
        .header_contents("wrapper.h", "#include <IpStdCInterface.h>\n")
        .allowlist_function("CreateIpoptProblem|FreeIpoptProblem|AddIpopt.*Option|OpenIpoptOutputFile|SetIntermediateCallback|IpoptSolve")
        .allowlist_type("ApplicationReturnStatus|Bool|Number|Index|Int")
        .rustified_enum("ApplicationReturnStatus")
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
