//! The README's examples cannot go stale: every `console` block is run, command by command,
//! against a real server (and the real binary), and its output compared with the one shown, each
//! number to the precision it is shown with.
use crate::common::spawn_app;
use wheelopt::config::Config;

/// One `$ command` of a console block and the output shown under it.
struct Example {
    command: String,
    shown: String,
}

/// The commands of the README's ```console blocks: a line starting with `$ ` (continued while
/// it ends with `\`), then the lines up to the next command or the block's end.
fn examples(readme: &str) -> Vec<Example> {
    let mut out: Vec<Example> = Vec::new();
    let mut in_block = false;
    let mut continued = false;
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            in_block = line.trim() == "```console";
            continue;
        }
        if !in_block {
            continue;
        }
        if let Some(cmd) = line.strip_prefix("$ ") {
            out.push(Example {
                command: cmd.to_string(),
                shown: String::new(),
            });
            continued = cmd.ends_with('\\');
        } else if let Some(last) = out.last_mut() {
            if continued {
                last.command.push('\n');
                last.command.push_str(line);
                continued = line.ends_with('\\');
            } else {
                last.shown.push_str(line);
                last.shown.push('\n');
            }
        }
    }
    out
}

/// A piece of an output: text to match literally, or a number.
#[derive(Debug, PartialEq)]
enum Piece {
    Text(String),
    Number(String),
}

/// Splits `s` into numbers and the text between them. A number starts with a digit (or a minus
/// sign before one) that does not continue a word, e.g. `example1` is text.
fn pieces(s: &str) -> Vec<Piece> {
    let chars: Vec<char> = s.chars().collect();
    let mut out = Vec::new();
    let mut text = String::new();
    let mut i = 0;
    while i < chars.len() {
        let word_before = i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
        let digit_at = |j: usize| chars.get(j).is_some_and(|c| c.is_ascii_digit());
        let starts = !word_before && (digit_at(i) || (chars[i] == '-' && digit_at(i + 1)));
        if !starts {
            text.push(chars[i]);
            i += 1;
            continue;
        }
        let mut j = i + 1;
        while j < chars.len() {
            let c = chars[j];
            let exponent_sign = (c == '-' || c == '+') && matches!(chars[j - 1], 'e' | 'E');
            if c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E' || exponent_sign {
                j += 1;
            } else {
                break;
            }
        }
        if !text.is_empty() {
            out.push(Piece::Text(std::mem::take(&mut text)));
        }
        out.push(Piece::Number(chars[i..j].iter().collect()));
        i = j;
    }
    if !text.is_empty() {
        out.push(Piece::Text(text));
    }
    out
}

/// Whether `actual` rounds to `shown` at the precision `shown` is written with.
fn same_to_shown_precision(shown: &str, actual: &str) -> bool {
    let (Ok(s), Ok(a)) = (shown.parse::<f64>(), actual.parse::<f64>()) else {
        return false;
    };
    let (mantissa, exponent) = match shown.find(['e', 'E']) {
        Some(k) => (&shown[..k], shown[k + 1..].parse::<i32>().unwrap_or(0)),
        None => (shown, 0),
    };
    let decimals = mantissa.find('.').map_or(0, |p| mantissa.len() - p - 1) as i32;
    let half_unit = 0.5 * 10f64.powi(exponent - decimals);
    (a - s).abs() <= half_unit * (1.0 + 1e-9)
}

/// Why `actual` is not the output `shown`, if it is not.
fn mismatch(shown: &str, actual: &str) -> Option<String> {
    let (s, a) = (pieces(shown.trim_end()), pieces(actual.trim_end()));
    if s.len() != a.len() {
        return Some(format!("{} pieces shown, {} printed", s.len(), a.len()));
    }
    for (s, a) in s.iter().zip(&a) {
        let same = match (s, a) {
            (Piece::Text(s), Piece::Text(a)) => s == a,
            (Piece::Number(s), Piece::Number(a)) => same_to_shown_precision(s, a),
            _ => false,
        };
        if !same {
            return Some(format!("shown {s:?}, printed {a:?}"));
        }
    }
    None
}

#[test]
fn outputs_compare_to_the_precision_shown() {
    assert!(mismatch("{\"t_f\":23.449}", "{\"t_f\":23.448757107495265}").is_none());
    assert!(mismatch("{\"t_f\":23.45}", "{\"t_f\":23.448757107495265}").is_none());
    assert!(mismatch("{\"t_f\":23.448}", "{\"t_f\":23.448757107495265}").is_some());
    assert!(mismatch("x 4.6e-14", "x 4.569643443340623e-14").is_none());
    assert!(mismatch("{\"example1\":2}", "{\"example1\":2}").is_none());
    assert!(mismatch("{\"status\":\"optimal\"}", "{\"status\":\"feasible\"}").is_some());
    assert!(mismatch("[1,2]", "[1,2,3]").is_some());
}

#[tokio::test(flavor = "multi_thread")]
async fn every_console_example_of_the_readme_prints_what_it_shows() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/README.md")).unwrap();
    let examples = examples(&readme);
    assert!(examples.len() >= 8, "{} console examples", examples.len());
    for tool in ["curl", "jq"] {
        let found = std::process::Command::new("sh")
            .args(["-c", &format!("command -v {tool}")])
            .output()
            .is_ok_and(|o| o.status.success());
        assert!(
            found,
            "the README's examples need {tool} (.ci/run installs it)"
        );
    }
    let app = spawn_app(Config::default()).await;
    let addr = app.addr.to_string();
    let scratch = tempfile_dir();
    for ex in examples {
        // The scratch directory first: the binary's own path may lie under /tmp.
        let command = ex
            .command
            .replace("/tmp/", &format!("{scratch}/"))
            .replace("localhost:8080", &addr)
            .replace("./target/release/wheelopt", env!("CARGO_BIN_EXE_wheelopt"));
        let out = tokio::task::spawn_blocking(move || {
            std::process::Command::new("bash")
                .args(["-c", &command])
                .current_dir(root)
                .output()
                .unwrap()
        })
        .await
        .unwrap();
        assert!(
            out.status.success(),
            "`{}` failed: {}",
            ex.command,
            String::from_utf8_lossy(&out.stderr)
        );
        let printed = String::from_utf8_lossy(&out.stdout);
        if let Some(why) = mismatch(&ex.shown, &printed) {
            panic!(
                "`{}`\nshows  {}\nprints {}\n({why})",
                ex.command, ex.shown, printed
            );
        }
    }
}

/// A fresh directory for the files the examples write under /tmp.
fn tempfile_dir() -> String {
    let dir = std::env::temp_dir().join(format!("wheelopt-readme-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.display().to_string()
}
