//! `bench new KIND NAME [--template T]`: scaffolds a plugin crate `plugins/NAME` (crate
//! `mecbench-NAME`, tag `NAME`) with a working, documented skeleton, a unit test and a suite,
//! and links it into the harness: `[workspace.dependencies]` and `[dependencies]` of the root `Cargo.toml` (and
//! `members`, unless its glob already covers `plugins/NAME`), a `use` line in `src/plugins.rs`,
//! and a line in the expected-plugin list of `tests/registry.rs`.
//!
//! Every file is computed first and checked (the name, that the crate and tag are new, that the
//! files to edit have the expected anchors); only then is anything written, and a write that
//! fails undoes those before it. The edits are textual: one inserted line each, the rest of the
//! file as it was.

use super::list::parse_kind;
use super::BadInput;
use crate::exit;
use mecbench_sdk::registry::{plugins_of, PluginKind};
use std::path::{Path, PathBuf};

/// `bench new`'s arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// scheduler, trajectory or learner.
    pub kind: String,
    /// The plugin's tag and folder: plugins/NAME, crate mecbench-NAME. Lowercase letters and
    /// digits, words joined by single hyphens, starting with a letter (e.g. lst, my-order).
    pub name: String,
    /// The repository root: the folder of the workspace's Cargo.toml.
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub dir: PathBuf,
    /// The skeleton: `heuristic`, a fixed rule of the kind (the default), or, for a learner,
    /// `reinforce`, a learner that trains (REINFORCE with a learned baseline, written over the
    /// backend interface of mecbench-backend and run on the CPU kernels of mecbench-kernels, no
    /// libtorch).
    #[arg(long, value_enum, default_value_t = Template::Heuristic)]
    pub template: Template,
}

/// Which skeleton `bench new` writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Template {
    /// A fixed rule: a scheduler, a trajectory, or a learner that never learns (the default).
    #[default]
    Heuristic,
    /// A learner that trains: REINFORCE with a learned baseline, a Gaussian policy and a value
    /// baseline, its update written over `mecbench_backend::ActorCritics` and run on
    /// `mecbench-kernels`' CPU backend (learners only).
    Reinforce,
}

impl Template {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Template::Heuristic => "heuristic",
            Template::Reinforce => "reinforce",
        }
    }
}

/// One file the scaffold writes: its path under the root and its whole new content.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileWrite {
    /// The path, relative to the repository root.
    pub path: PathBuf,
    /// The new content.
    pub content: String,
    /// True for a file the scaffold creates, false for one it edits.
    pub created: bool,
}

/// What `bench new` will do: every file to write, and notes for the user.
#[derive(Clone, Debug)]
pub struct Scaffold {
    /// The plugin's kind.
    pub kind: PluginKind,
    /// The skeleton it is written from.
    pub template: Template,
    /// Its tag (and folder name).
    pub name: String,
    /// The files, in the order they are written.
    pub files: Vec<FileWrite>,
    /// Things left to the user (an anchor that was not found in an optional file).
    pub notes: Vec<String>,
}

/// The longest NAME accepted.
pub const MAX_NAME_LEN: usize = 40;

/// Checks NAME: lowercase ASCII letters and digits in words joined by single hyphens, starting
/// with a letter, at most [`MAX_NAME_LEN`] characters. Such a name is a valid crate name
/// (`mecbench-NAME`), crate identifier (`mecbench_NAME`), folder name and plugin tag.
pub fn check_name(name: &str) -> Result<(), NewError> {
    let bad = |why: &str| {
        Err(NewError::Name {
            name: name.escape_default().to_string(),
            why: why.to_string(),
        })
    };
    if name.is_empty() {
        return bad("it is empty");
    }
    if name.len() > MAX_NAME_LEN {
        return bad(&format!("it is longer than {MAX_NAME_LEN} characters"));
    }
    if !name.starts_with(|c: char| c.is_ascii_lowercase()) {
        return bad("it must start with a lowercase letter");
    }
    if let Some(c) = name
        .chars()
        .find(|&c| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'))
    {
        return bad(&format!(
            "`{}` is not a lowercase letter, digit or `-`",
            c.escape_default()
        ));
    }
    if name.ends_with('-') || name.contains("--") {
        return bad("hyphens must join words (no trailing or double `-`)");
    }
    Ok(())
}

/// Why `bench new` cannot scaffold a plugin, or could not write it.
#[derive(Debug, thiserror::Error)]
pub enum NewError {
    /// NAME is not a valid plugin name.
    #[error("`{name}` is not a valid plugin name: {why} (e.g. lst, my-order)")]
    Name {
        /// The name, escaped.
        name: String,
        /// What is wrong with it.
        why: String,
    },
    /// A file to edit lacks what the edit needs, or already holds the plugin.
    #[error("{0}")]
    Edit(String),
    /// A file could not be read, written or its folder created.
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// `read`, `write` or `create`.
        action: &'static str,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// `my-order` -> `MyOrder`: the config struct's name.
fn type_name(name: &str) -> String {
    name.split('-')
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// The trait's name in the sdk and in `register_plugin!`.
fn trait_name(kind: PluginKind) -> &'static str {
    match kind {
        PluginKind::Scheduler => "Scheduler",
        PluginKind::Trajectory => "Trajectory",
        PluginKind::Learner => "Learner",
    }
}

/// The sections of a TOML file: `(header, first line, end line)` with lines as indices, the
/// header `""` for the lines before the first one.
fn toml_sections(lines: &[&str]) -> Vec<(String, usize, usize)> {
    let mut out = vec![(String::new(), 0, lines.len())];
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            if let Some(last) = out.last_mut() {
                last.2 = i;
            }
            out.push((t.to_string(), i + 1, lines.len()));
        }
    }
    out
}

/// Joins lines back with the file's trailing newline.
fn join(lines: &[String], trailing_newline: bool) -> String {
    let mut s = lines.join("\n");
    if trailing_newline {
        s.push('\n');
    }
    s
}

/// Inserts `line` into the run of lines of `lines[from..to]` that `is_entry` accepts, at its
/// sorted place by `key` (after the last entry that sorts before it), or after the last entry
/// when the run is unsorted. Returns false when the range holds no entry.
fn insert_sorted(
    lines: &mut Vec<String>,
    from: usize,
    to: usize,
    line: String,
    is_entry: impl Fn(&str) -> bool,
    key: impl Fn(&str) -> String,
) -> bool {
    let entries: Vec<usize> = (from..to).filter(|&i| is_entry(&lines[i])).collect();
    let Some(&last) = entries.last() else {
        return false;
    };
    let keys: Vec<String> = entries.iter().map(|&i| key(&lines[i])).collect();
    let new_key = key(&line);
    let at = if keys.windows(2).all(|w| w[0] <= w[1]) {
        entries
            .iter()
            .zip(&keys)
            .find(|(_, k)| **k > new_key)
            .map_or(last + 1, |(&i, _)| i)
    } else {
        last + 1
    };
    lines.insert(at, line);
    true
}

/// The root `Cargo.toml` with the new crate in the workspace and the harness.
fn edit_cargo_toml(text: &str, name: &str) -> Result<String, NewError> {
    let krate = format!("mecbench-{name}");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let refs: Vec<&str> = text.lines().collect();
    let sections = toml_sections(&refs);
    let find = |h: &str| sections.iter().find(|s| s.0 == h).cloned();
    let (Some(ws), Some(wsdeps), Some(deps)) = (
        find("[workspace]"),
        find("[workspace.dependencies]"),
        find("[dependencies]"),
    ) else {
        return Err(NewError::Edit(
            "Cargo.toml lacks a [workspace], [workspace.dependencies] or [dependencies] section: \
             is it the mecbench workspace's?"
                .into(),
        ));
    };
    let starts = |l: &str, key: &str| {
        l.trim_start()
            .strip_prefix(key)
            .is_some_and(|r| r.trim_start().starts_with(['=', '.']))
    };
    if (wsdeps.1..wsdeps.2).any(|i| starts(&lines[i], &krate))
        || (deps.1..deps.2).any(|i| starts(&lines[i], &krate))
    {
        return Err(NewError::Edit(format!(
            "Cargo.toml already names the crate `{krate}`"
        )));
    }
    // Edits from the bottom up, so that the earlier line numbers stay valid.
    let mut edits: Vec<(usize, usize, String, &str)> = vec![
        (
            deps.1,
            deps.2,
            format!("{krate}.workspace = true"),
            "[dependencies]",
        ),
        (
            wsdeps.1,
            wsdeps.2,
            format!("{krate} = {{ path = \"plugins/{name}\" }}"),
            "[workspace.dependencies]",
        ),
    ];
    edits.sort_by_key(|e| std::cmp::Reverse(e.0));
    for (from, to, line, section) in edits {
        let ok = insert_sorted(
            &mut lines,
            from,
            to,
            line,
            |l| l.trim_start().starts_with("mecbench-"),
            |l| l.split(['=', '.', ' ']).next().unwrap_or("").to_string(),
        );
        if !ok {
            return Err(NewError::Edit(format!(
                "Cargo.toml's {section} names no `mecbench-*` crate to add `{krate}` beside"
            )));
        }
    }
    // `members`: a glob over plugins/ already covers the new folder.
    let members = (ws.1..ws.2).find(|&i| starts(&lines[i], "members"));
    match members {
        Some(i) if lines[i].contains("\"plugins/*\"") => {}
        Some(i) if lines[i].trim_end().ends_with(']') => {
            let l = &lines[i];
            let close = l.rfind(']').unwrap_or(l.len());
            let inner = l[..close].trim_end();
            let sep = if inner.ends_with('[') || inner.ends_with(',') {
                ""
            } else {
                ", "
            };
            lines[i] = format!("{inner}{sep}\"plugins/{name}\"]");
        }
        Some(i) => {
            // A list over several lines: a line of its own before the closing bracket.
            let close = (i..ws.2)
                .find(|&j| lines[j].trim_start().starts_with(']'))
                .ok_or_else(|| {
                    NewError::Edit("Cargo.toml: cannot find the end of [workspace] members".into())
                })?;
            lines.insert(close, format!("    \"plugins/{name}\","));
        }
        None => {
            return Err(NewError::Edit(
                "Cargo.toml's [workspace] has no `members` list".into(),
            ))
        }
    }
    Ok(join(&lines, text.ends_with('\n')))
}

/// `src/plugins.rs` with the `use` line that links the new crate.
fn edit_plugins_rs(text: &str, name: &str) -> Result<String, NewError> {
    let ident = format!("mecbench_{}", name.replace('-', "_"));
    let line = format!("use {ident} as _;");
    if text.lines().any(|l| l.trim() == line) {
        return Err(NewError::Edit(format!(
            "src/plugins.rs already links `{ident}`"
        )));
    }
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len();
    let is_use = |l: &str| l.starts_with("use mecbench_") && l.ends_with(" as _;");
    if !insert_sorted(&mut lines, 0, n, line, is_use, |l| l.to_string()) {
        return Err(NewError::Edit(
            "src/plugins.rs has no `use mecbench_... as _;` line to add one beside".into(),
        ));
    }
    Ok(join(&lines, text.ends_with('\n')))
}

/// The anchor of the expected-plugin list in `tests/registry.rs`.
pub const REGISTRY_ANCHOR: &str = "const EXPECTED: &[(PluginKind, &str)] = &[";

/// The tags of `kind` in the expected-plugin list of `tests/registry.rs`, if it has one.
fn registry_tags(text: &str, kind: PluginKind) -> Option<Vec<String>> {
    let start = text.find(REGISTRY_ANCHOR)?;
    let body = &text[start + REGISTRY_ANCHOR.len()..];
    let body = &body[..body.find("];")?];
    let prefix = format!("(PluginKind::{}, \"", trait_name(kind));
    Some(
        body.lines()
            .filter_map(|l| l.trim().strip_prefix(&prefix))
            .filter_map(|r| r.split('"').next())
            .map(str::to_string)
            .collect(),
    )
}

/// `tests/registry.rs` with the new plugin in its expected list, or `None` without the list.
fn edit_registry_rs(text: &str, kind: PluginKind, name: &str) -> Option<String> {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let from = lines.iter().position(|l| l.trim() == REGISTRY_ANCHOR)? + 1;
    let to = (from..lines.len()).find(|&i| lines[i].trim() == "];")?;
    let rank = |l: &str| {
        let l = l.trim();
        let k = ["Scheduler", "Trajectory", "Learner"]
            .iter()
            .position(|k| l.starts_with(&format!("(PluginKind::{k},")))
            .unwrap_or(3);
        format!("{k}{l}")
    };
    let line = format!("    (PluginKind::{}, \"{name}\"),", trait_name(kind));
    let is_entry = |l: &str| l.trim().starts_with("(PluginKind::");
    if !insert_sorted(&mut lines, from, to, line.clone(), is_entry, rank) {
        lines.insert(to, line);
    }
    Some(join(&lines, text.ends_with('\n')))
}

fn read(root: &Path, rel: &str) -> Result<String, BadInput> {
    std::fs::read_to_string(root.join(rel))
        .map_err(|e| BadInput::msg(format!("{}: cannot read: {e}", root.join(rel).display())))
}

/// Works out every file `bench new KIND NAME --template TEMPLATE` writes under the repository
/// root `root`, and checks that it can: the template is one of the kind's, the name is valid,
/// the crate and tag are new, and the files to edit are the workspace's. Nothing is written.
pub fn plan(
    root: &Path,
    kind: PluginKind,
    name: &str,
    template: Template,
) -> Result<Scaffold, BadInput> {
    if template == Template::Reinforce && kind != PluginKind::Learner {
        return Err(BadInput::msg(format!(
            "--template reinforce writes a learner, not a {kind}: `bench new learner {name} \
             --template reinforce`, or `bench new {kind} {name}` for the {kind} skeleton"
        )));
    }
    check_name(name).map_err(BadInput::of)?;
    let cargo = read(root, "Cargo.toml").map_err(|e| {
        BadInput::msg(format!(
            "{e}\n(--dir must be the repository root, the folder of the workspace's Cargo.toml)"
        ))
    })?;
    if !cargo.lines().any(|l| l.trim() == "[workspace]") {
        return Err(BadInput::msg(format!(
            "{}: not a workspace manifest (no [workspace]): --dir must be the repository root",
            root.join("Cargo.toml").display()
        )));
    }
    let folder = root.join("plugins").join(name);
    if folder.exists() {
        return Err(BadInput::msg(format!(
            "{} already exists: choose another name, or remove it first",
            folder.display()
        )));
    }
    let registry_rs = std::fs::read_to_string(root.join("tests/registry.rs")).ok();
    let registered = plugins_of(kind).iter().any(|p| p.name == name)
        || registry_rs
            .as_deref()
            .and_then(|t| registry_tags(t, kind))
            .is_some_and(|tags| tags.iter().any(|t| t == name));
    if registered {
        let names: Vec<&str> = plugins_of(kind).iter().map(|p| p.name).collect();
        return Err(BadInput::msg(format!(
            "a {kind} `{name}` is already registered (the {} are {}): choose another name",
            kind.plural(),
            names.join(", ")
        )));
    }
    let wrap = |file: &'static str| {
        move |e: NewError| BadInput::msg(format!("{}: {e}", root.join(file).display()))
    };
    let cargo = edit_cargo_toml(&cargo, name).map_err(wrap("Cargo.toml"))?;
    let plugins_rs =
        edit_plugins_rs(&read(root, "src/plugins.rs")?, name).map_err(wrap("src/plugins.rs"))?;
    let dir = PathBuf::from("plugins").join(name);
    let mut files = vec![
        FileWrite {
            path: dir.join("Cargo.toml"),
            content: fill(manifest_template(template), name),
            created: true,
        },
        FileWrite {
            path: dir.join("src/lib.rs"),
            content: fill(lib_template(kind, template), name),
            created: true,
        },
        FileWrite {
            path: dir.join("suite.yaml"),
            content: fill(suite_template(kind, template), name),
            created: true,
        },
        FileWrite {
            path: "Cargo.toml".into(),
            content: cargo,
            created: false,
        },
        FileWrite {
            path: "src/plugins.rs".into(),
            content: plugins_rs,
            created: false,
        },
    ];
    let mut notes = Vec::new();
    match registry_rs.and_then(|t| edit_registry_rs(&t, kind, name)) {
        Some(content) => files.push(FileWrite {
            path: "tests/registry.rs".into(),
            content,
            created: false,
        }),
        None => notes.push(format!(
            "tests/registry.rs has no `{REGISTRY_ANCHOR}` list: add ({kind}, \"{name}\") to the \
             plugins it expects yourself"
        )),
    }
    Ok(Scaffold {
        kind,
        template,
        name: name.to_string(),
        files,
        notes,
    })
}

/// Writes the scaffold's files under `root`. On a failure it removes what it created and puts
/// back what it edited, so that the tree is as it was.
pub fn apply(root: &Path, s: &Scaffold) -> Result<(), NewError> {
    let folder = root.join("plugins").join(&s.name);
    let mut edited: Vec<(PathBuf, String)> = Vec::new();
    let io = |path: &Path, action: &'static str| {
        let path = path.to_path_buf();
        move |source| NewError::Io {
            path,
            action,
            source,
        }
    };
    let result = (|| -> Result<(), NewError> {
        for f in &s.files {
            let path = root.join(&f.path);
            if f.created {
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent).map_err(io(parent, "create"))?;
                }
            } else {
                let old = std::fs::read_to_string(&path).map_err(io(&path, "read"))?;
                edited.push((path.clone(), old));
            }
            // Through a temporary file and a rename, so that no file is ever half written.
            let tmp = path.with_extension("bench-new.tmp");
            std::fs::write(&tmp, &f.content)
                .and_then(|()| std::fs::rename(&tmp, &path))
                .map_err(|e| {
                    let _ = std::fs::remove_file(&tmp);
                    io(&path, "write")(e)
                })?;
        }
        Ok(())
    })();
    if result.is_err() {
        for (path, old) in edited.iter().rev() {
            let _ = std::fs::write(path, old);
        }
        let _ = std::fs::remove_dir_all(&folder);
    }
    result
}

/// `bench new KIND NAME [--dir DIR] [--template TEMPLATE]`.
pub fn cmd(args: &Args) -> anyhow::Result<i32> {
    let kind = parse_kind(&args.kind)?;
    let s = plan(&args.dir, kind, &args.name, args.template)?;
    apply(&args.dir, &s).map_err(|e| anyhow::anyhow!("{e} (nothing was changed)"))?;
    print!("{}", report(&s));
    Ok(exit::OK)
}

/// What `bench new` prints after writing: the files and the next commands.
pub fn report(s: &Scaffold) -> String {
    let mut out = format!(
        "new {} `{}` in crate mecbench-{} (template {}):\n",
        s.kind,
        s.name,
        s.name,
        s.template.name()
    );
    for f in &s.files {
        let verb = if f.created { "wrote " } else { "edited" };
        out.push_str(&format!("  {verb} {}\n", f.path.display()));
    }
    for n in &s.notes {
        out.push_str(&format!("note: {n}\n"));
    }
    out.push_str(&format!(
        "next:\n  cargo build --release\n  ./target/release/bench list {kind} {name}\n  \
         ./target/release/bench run plugins/{name}/suite.yaml\n  \
         cargo test -p mecbench-{name}            # its tests\n  \
         bash scripts/plugin-test.sh mecbench-{name}  # alone, without libtorch\n",
        kind = s.kind,
        name = s.name
    ));
    out
}

fn fill(template: &str, name: &str) -> String {
    template
        .replace("__ident__", &format!("mecbench_{}", name.replace('-', "_")))
        .replace("__NAME__", name)
        .replace("__Type__", &type_name(name))
}

// The templates are files of their own (src/cli/templates/), each a working plugin crate once
// `__NAME__`, `__Type__` and `__ident__` are filled in; tests/scaffold.rs builds and tests the
// crate of every kind, and scripts/plugin-test.sh fills in and tests the reinforce template
// (with sed, as `fill` does) without libtorch.

/// The `Cargo.toml` template: the sdk, serde and typetag; the reinforce learner adds
/// `mecbench-backend` (the interface its update is written over, and the loss heads),
/// `mecbench-kernels` (the CPU backend) and `serde_json` (its saved parameters).
fn manifest_template(template: Template) -> &'static str {
    match template {
        Template::Heuristic => include_str!("templates/manifest.toml"),
        Template::Reinforce => include_str!("templates/reinforce.manifest.toml"),
    }
}

/// The `src/lib.rs` template of a plugin of `kind` (`plan` has checked that `template` is one of
/// the kind's).
fn lib_template(kind: PluginKind, template: Template) -> &'static str {
    match (kind, template) {
        (PluginKind::Learner, Template::Reinforce) => include_str!("templates/reinforce.rs"),
        (PluginKind::Scheduler, _) => include_str!("templates/scheduler.rs"),
        (PluginKind::Trajectory, _) => include_str!("templates/trajectory.rs"),
        (PluginKind::Learner, Template::Heuristic) => include_str!("templates/learner.rs"),
    }
}

/// The `suite.yaml` template of a plugin of `kind`.
fn suite_template(kind: PluginKind, template: Template) -> &'static str {
    match (kind, template) {
        (PluginKind::Learner, Template::Reinforce) => {
            include_str!("templates/reinforce.suite.yaml")
        }
        (PluginKind::Scheduler, _) => include_str!("templates/scheduler.suite.yaml"),
        (PluginKind::Trajectory, _) => include_str!("templates/trajectory.suite.yaml"),
        (PluginKind::Learner, Template::Heuristic) => include_str!("templates/learner.suite.yaml"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert!(check_name("lst").is_ok());
        assert!(check_name("my-order2").is_ok());
        for bad in ["", "Lst", "2x", "a_b", "a--b", "a-", "a b", "ü"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
        assert!(check_name(&"a".repeat(MAX_NAME_LEN + 1)).is_err());
        assert_eq!(type_name("my-order2"), "MyOrder2");
    }

    #[test]
    fn cargo_toml_gets_one_line_in_each_list() {
        let before = "[workspace]\nmembers = [\"plugins/*\"]\n\n[workspace.dependencies]\nserde = \"1\"\nmecbench-sdk = { path = \"plugins/sdk\" }\nmecbench-trajectories = { path = \"plugins/trajectories\" }\n\n[package]\nname = \"mecbench\"\n\n[dependencies]\nmecbench-sdk.workspace = true\nmecbench-trajectories.workspace = true\nserde.workspace = true\n";
        let after = edit_cargo_toml(before, "spin").expect("edits");
        assert_eq!(
            after,
            before
                .replace(
                    "mecbench-trajectories = {",
                    "mecbench-spin = { path = \"plugins/spin\" }\nmecbench-trajectories = {"
                )
                .replace(
                    "mecbench-trajectories.workspace",
                    "mecbench-spin.workspace = true\nmecbench-trajectories.workspace"
                )
        );
        assert!(edit_cargo_toml(&after, "spin")
            .expect_err("twice")
            .to_string()
            .contains("already names the crate `mecbench-spin`"));
        // An explicit member list gets the folder.
        let listed = before.replace("\"plugins/*\"", "\"plugins/sdk\"");
        let after = edit_cargo_toml(&listed, "spin").expect("edits");
        assert!(after.contains("members = [\"plugins/sdk\", \"plugins/spin\"]\n"));
        // An unsorted list gets the line at its end.
        let unsorted = before.replace(
            "mecbench-sdk = { path = \"plugins/sdk\" }\nmecbench-trajectories = { path = \"plugins/trajectories\" }",
            "mecbench-trajectories = { path = \"plugins/trajectories\" }\nmecbench-sdk = { path = \"plugins/sdk\" }",
        );
        let after = edit_cargo_toml(&unsorted, "abc").expect("edits");
        assert!(after.contains("mecbench-sdk = { path = \"plugins/sdk\" }\nmecbench-abc = { path = \"plugins/abc\" }\n"), "{after}");
    }

    #[test]
    fn plugins_rs_and_registry_rs_get_a_sorted_line() {
        let p = "//! doc\n\nuse mecbench_learners as _;\nuse mecbench_schedulers as _;\n\npub fn linked() {}\n";
        assert_eq!(
            edit_plugins_rs(p, "my-order").expect("edits"),
            p.replace(
                "use mecbench_schedulers",
                "use mecbench_my_order as _;\nuse mecbench_schedulers"
            )
        );
        let r = format!(
            "{REGISTRY_ANCHOR}\n    (PluginKind::Scheduler, \"fcfs\"),\n    (PluginKind::Scheduler, \"sa\"),\n    (PluginKind::Trajectory, \"tour\"),\n    (PluginKind::Learner, \"greedy\"),\n];\n"
        );
        let edited = edit_registry_rs(&r, PluginKind::Scheduler, "lst").expect("list");
        assert_eq!(
            edited,
            r.replace(
                "    (PluginKind::Scheduler, \"sa\")",
                "    (PluginKind::Scheduler, \"lst\"),\n    (PluginKind::Scheduler, \"sa\")"
            )
        );
        assert_eq!(
            registry_tags(&edited, PluginKind::Scheduler),
            Some(vec!["fcfs".into(), "lst".into(), "sa".into()])
        );
        let edited = edit_registry_rs(&r, PluginKind::Learner, "zz").expect("list");
        assert!(
            edited.ends_with("(PluginKind::Learner, \"zz\"),\n];\n"),
            "{edited}"
        );
    }
}
