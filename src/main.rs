use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    quiet_headless_runtime_dir();
    let cli = dexmap::cli::Cli::parse();
    dexmap::cli::exit(dexmap::cli::run(cli))
}

/// Mesa's software adapters print "XDG_RUNTIME_DIR is invalid or not set" on every probe of a
/// headless machine. Where it is unset or not a folder, point it at a private folder of our own
/// (before any thread starts, so that changing the environment is safe).
fn quiet_headless_runtime_dir() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{MetadataExt, PermissionsExt};
        let valid =
            std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
        if valid {
            return;
        }
        let uid = std::fs::metadata("/proc/self").map_or(0, |m| m.uid());
        let dir = std::env::temp_dir().join(format!("dexmap-runtime-{uid}"));
        if std::fs::create_dir_all(&dir).is_ok()
            && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
        {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}
