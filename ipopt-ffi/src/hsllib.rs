//! Where an Ipopt without `LSL_setMA27` (3.14) finds our LDLᵀ: the
//! `tactool-hsl` cdylib, which Ipopt loads itself through its `hsllib`
//! option. Looked for once per process: `$TACTOOL_HSLLIB` if set (and
//! nothing else then, so a wrong path is not hidden by another copy), else
//! `libtactool_hsl.so` beside the executable, one directory up (cargo puts
//! test binaries in `target/<profile>/deps/`, the library in both) or in
//! `../lib/tactool/` from it (an install: `/usr/local/bin/tactool`,
//! `/usr/local/lib/tactool/libtactool_hsl.so`).
use std::ffi::{c_char, c_int, c_void, CString, OsString};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The variable that names the library.
const ENV: &str = "TACTOOL_HSLLIB";
const FILE: &str = "libtactool_hsl.so";

/// The library for this process, or why there is none: found once.
fn lookup() -> &'static Result<PathBuf, String> {
    static LOOKUP: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    LOOKUP.get_or_init(|| {
        let env = std::env::var_os(ENV);
        let exe = std::env::current_exe().ok();
        find(env.clone(), exe.as_deref()).ok_or_else(|| {
            let need = "it needs HSLLoader's LSL_setMA27 (Ipopt 3.11) or the tactool-hsl library for Ipopt's `hsllib`";
            match env {
                Some(p) => format!("{need}, and {ENV}={} is not a file", Path::new(&p).display()),
                None => format!("{need}: set {ENV}, or put {FILE} beside the executable"),
            }
        })
    })
}

/// The library for this process, if there is one.
pub(crate) fn path() -> Option<&'static Path> {
    lookup().as_deref().ok()
}

/// Why [`path`] found none, for the error that refuses `ldl`.
pub(crate) fn missing() -> &'static str {
    lookup().as_ref().err().map_or("", String::as_str)
}

/// The library for a solve that uses it, opened once by this process and
/// never closed. Ipopt 3.14 opens it for each solve and closes it after;
/// with this handle held its close leaves the library mapped, so what the
/// library keeps between solves (the analyses of a KKT pattern, which MPC
/// steps repeat) survives. Ipopt's open finds the same file and so the same
/// copy, whose [`Hooks`] this handle reaches. Only a process that solves
/// with it opens it.
pub(crate) fn pinned() -> Option<(&'static Path, Option<&'static Hooks>)> {
    static PIN: OnceLock<Option<Hooks>> = OnceLock::new();
    let lib = path()?;
    Some((lib, PIN.get_or_init(|| pin(lib)).as_ref()))
}

/// The library's two solve hooks (`ipopt_ffi::hsl`'s
/// `tactool_hsl_begin_solve_v1`, `tactool_hsl_end_solve_v1`): the copy Ipopt
/// loads learns the problem's constraint rows, and its failures come back as
/// [`crate::StopReason::LinearSolver`]. A library without them (another
/// HSL) still solves; its failures are its own.
pub(crate) struct Hooks {
    begin: Begin,
    end: End,
}

type Begin = extern "C" fn(usize, bool);
type End = unsafe extern "C" fn(*mut u8, usize) -> usize;

impl Hooks {
    pub(crate) fn begin(&self, constraints: usize, inject_panic: bool) {
        (self.begin)(constraints, inject_panic)
    }

    /// The solve's first failure in the library, if any.
    pub(crate) fn end(&self) -> Option<String> {
        let mut buf = [0u8; 1024];
        // SAFETY: `buf` holds `buf.len()` writable bytes.
        let len = unsafe { (self.end)(buf.as_mut_ptr(), buf.len()) };
        (len > 0).then(|| String::from_utf8_lossy(&buf[..len.min(buf.len())]).into_owned())
    }
}

fn pin(lib: &Path) -> Option<Hooks> {
    extern "C" {
        fn dlopen(filename: *const c_char, flags: c_int) -> *mut c_void;
        fn dlsym(handle: *mut c_void, symbol: *const c_char) -> *mut c_void;
    }
    const RTLD_NOW: c_int = 2;
    let name = CString::new(lib.as_os_str().as_bytes()).ok()?;
    // SAFETY: `name` is NUL-terminated and outlives the call; a null result
    // (not loadable) leaves Ipopt to report it at the solve. The handle is
    // deliberately never closed.
    let handle = unsafe { dlopen(name.as_ptr(), RTLD_NOW) };
    if handle.is_null() {
        return None;
    }
    // SAFETY: `handle` is live (never closed); the names are NUL-terminated.
    let (begin, end) = unsafe {
        (
            dlsym(handle, c"tactool_hsl_begin_solve_v1".as_ptr()),
            dlsym(handle, c"tactool_hsl_end_solve_v1".as_ptr()),
        )
    };
    if begin.is_null() || end.is_null() {
        return None;
    }
    // SAFETY: the symbols are tactool-hsl's, with these prototypes (the
    // `_v1` in their names is the prototypes' version), and stay mapped for
    // the process: the handle is never closed.
    unsafe {
        Some(Hooks {
            begin: std::mem::transmute::<*mut c_void, Begin>(begin),
            end: std::mem::transmute::<*mut c_void, End>(end),
        })
    }
}

fn find(env: Option<OsString>, exe: Option<&Path>) -> Option<PathBuf> {
    if let Some(p) = env {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let dir = exe?.parent()?;
    let up = dir.parent();
    [
        Some(dir.join(FILE)),
        up.map(|d| d.join(FILE)),
        up.map(|d| d.join("lib/tactool").join(FILE)),
    ]
    .into_iter()
    .flatten()
    .find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variable_wins_and_is_not_second_guessed() {
        let dir = std::env::temp_dir().join(format!("hsllib-{}", std::process::id()));
        let deps = dir.join("deps");
        std::fs::create_dir_all(&deps).unwrap();
        let exe = deps.join("test-binary");
        // Nothing there yet.
        assert_eq!(find(None, Some(&exe)), None);
        // One directory up (cargo's target/<profile>/), then beside it.
        let up = dir.join(FILE);
        std::fs::write(&up, b"").unwrap();
        assert_eq!(find(None, Some(&exe)), Some(up.clone()));
        let beside = deps.join(FILE);
        std::fs::write(&beside, b"").unwrap();
        assert_eq!(find(None, Some(&exe)), Some(beside.clone()));
        // An install's lib/tactool/, after the other two.
        let bin = dir.join("bin");
        let lib = dir.join("lib/tactool");
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::create_dir_all(&lib).unwrap();
        let installed = bin.join("tactool");
        assert_eq!(find(None, Some(&installed)), Some(up.clone()));
        std::fs::remove_file(&up).unwrap();
        assert_eq!(find(None, Some(&installed)), None);
        std::fs::write(lib.join(FILE), b"").unwrap();
        assert_eq!(find(None, Some(&installed)), Some(lib.join(FILE)));
        std::fs::write(&up, b"").unwrap();
        // The variable names it; a missing file is no library, even with
        // one beside the executable.
        assert_eq!(find(Some(up.clone().into()), Some(&exe)), Some(up));
        let missing = dir.join("nope.so");
        assert_eq!(find(Some(missing.into()), Some(&exe)), None);
        assert_eq!(find(None, None), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
