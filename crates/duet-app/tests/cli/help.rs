//! The README and `--help` agree: every `--flag` the README shows for `duet SUBCOMMAND` is in
//! that subcommand's `--help`, and every subcommand it runs exists.

use std::collections::{BTreeMap, BTreeSet};

use super::duet;

use duet_tests::repo_root;

/// `duet ARGS --help`, as text; fails the test when it does not succeed.
fn help(args: &[&str]) -> String {
    let mut all = args.to_vec();
    all.push("--help");
    let out = duet(&all);
    assert!(
        out.status.success(),
        "duet {} failed: {}",
        all.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The subcommands a help text lists under "Commands:" (without `help`).
fn subcommands(help: &str) -> BTreeSet<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_owned)
        .collect()
}

/// Every `--flag` named in a text.
fn flags(text: &str) -> BTreeSet<String> {
    let bytes = text.as_bytes();
    let mut found = BTreeSet::new();
    let mut i = 0;
    while let Some(at) = text[i..].find("--") {
        let start = i + at;
        let before = start.checked_sub(1).map(|b| bytes[b]);
        let mut end = start + 2;
        while end < bytes.len()
            && (bytes[end].is_ascii_lowercase()
                || bytes[end].is_ascii_digit()
                || bytes[end] == b'-')
        {
            end += 1;
        }
        let word_start = before.is_none_or(|b| !b.is_ascii_alphanumeric() && b != b'-');
        if word_start && end > start + 2 && bytes[start + 2].is_ascii_lowercase() {
            found.insert(text[start..end].to_owned());
        }
        i = end.max(start + 2);
    }
    found
}

/// The README's code: the lines of its fenced blocks (a line ending in `\` joined with the
/// next) and its inline code spans (which may run over a line end), each one string.
fn code_in(markdown: &str) -> Vec<String> {
    let mut code = Vec::new();
    let mut prose = String::new();
    let mut fenced = false;
    let mut continued = String::new();
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            match line.trim_end().strip_suffix('\\') {
                Some(head) => continued.push_str(head),
                None => {
                    continued.push_str(line);
                    code.push(std::mem::take(&mut continued));
                }
            }
        } else {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    code.extend(
        prose
            .split('`')
            .skip(1)
            .step_by(2)
            .map(|span| span.replace('\n', " ")),
    );
    code
}

/// Each `duet ...` command line in a piece of code: the text after `duet ` up to a shell
/// comment, `&&` or `;`.
fn commands_in(code: &str) -> Vec<String> {
    let bytes = code.as_bytes();
    let mut found = Vec::new();
    let mut i = 0;
    while let Some(at) = code[i..].find("duet") {
        let start = i + at;
        let after = start + 4;
        i = after;
        let starts_word = start == 0 || matches!(bytes[start - 1], b' ' | b'(' | b'\t');
        if !starts_word || bytes.get(after) != Some(&b' ') {
            continue;
        }
        let rest = &code[after + 1..];
        let end = [" #", "&&", ";"]
            .iter()
            .filter_map(|t| rest.find(t))
            .min()
            .unwrap_or(rest.len());
        found.push(rest[..end].trim().to_owned());
    }
    found
}

/// The README's `duet` commands, by the subcommand path whose help must hold their flags
/// (`[]` for `duet` itself, `["data", "stats"]` for `duet data stats`).
fn readme_commands(
    readme: &str,
    top: &BTreeSet<String>,
) -> BTreeMap<Vec<String>, BTreeSet<String>> {
    let mut commands: BTreeMap<Vec<String>, BTreeSet<String>> = BTreeMap::new();
    for code in code_in(readme) {
        for command in commands_in(&code) {
            let mut words = command.split_whitespace();
            let mut path = Vec::new();
            if let Some(first) = words.clone().next()
                && !first.starts_with('-')
            {
                if !top.contains(first) {
                    // `duet` followed by prose-like text in a code span is no command; a word
                    // that looks like a subcommand but is none is a README mistake.
                    assert!(
                        !first.chars().all(|c| c.is_ascii_lowercase()) || first.len() < 3,
                        "the README runs `duet {first}`, which is not a subcommand: {command}"
                    );
                    continue;
                }
                path.push(first.to_owned());
                words.next();
                if first == "data"
                    && let Some(second) = words.next()
                {
                    path.push(second.to_owned());
                }
            }
            commands
                .entry(path)
                .or_default()
                .extend(flags(&words.collect::<Vec<_>>().join(" ")));
        }
    }
    commands
}

#[test]
fn every_flag_the_readme_shows_is_in_its_subcommands_help() {
    let readme = std::fs::read_to_string(repo_root().join("README.md")).expect("README.md");
    let top_help = help(&[]);
    let top = subcommands(&top_help);
    assert!(top.contains("edit") && top.contains("train"), "{top_help}");
    let commands = readme_commands(&readme, &top);
    let shown: usize = commands.values().map(BTreeSet::len).sum();
    assert!(
        commands.len() >= 8 && shown >= 30,
        "the README's commands were not found (read {} commands with {shown} flags): is the \
         parser still right?",
        commands.len()
    );
    let mut missing = Vec::new();
    for (path, readme_flags) in &commands {
        let args: Vec<&str> = path.iter().map(String::as_str).collect();
        let text = help(&args);
        let known = flags(&text);
        for flag in readme_flags {
            if flag != "--help" && !known.contains(flag) {
                missing.push(format!("duet {} {flag}", path.join(" ")));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "the README shows flags that `--help` does not have: {}",
        missing.join(", ")
    );
}

#[test]
fn the_readme_parser_reads_continued_lines_spans_and_nested_subcommands() {
    let top: BTreeSet<String> = ["data", "eval", "edit"].map(str::to_owned).into();
    let readme = "Run `duet eval --data D\n--out r.md` then\n\n```sh\nduet edit --scene s.json \\\n    --data D   # --not-this\nduet data stats A B --json && duet eval --seed 1\n```\n";
    let commands = readme_commands(readme, &top);
    let get = |p: &[&str]| -> Vec<String> {
        let key: Vec<String> = p.iter().map(|s| (*s).to_owned()).collect();
        commands[&key].iter().cloned().collect()
    };
    assert_eq!(get(&["eval"]), ["--data", "--out", "--seed"]);
    assert_eq!(get(&["edit"]), ["--data", "--scene"]);
    assert_eq!(get(&["data", "stats"]), ["--json"]);
    assert_eq!(
        flags("x [--fps 30] --scale S|auto -- y --x2 a--b"),
        ["--fps", "--scale", "--x2"].map(str::to_owned).into()
    );
}
