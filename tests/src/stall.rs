//! What stalled processes were doing, for a test's failure message: the stacks of their threads and the end
//! of their logs, taken before the test kills them.

use std::fmt::Write as _;
use std::path::Path;

/// The fields of a `/proc/.../stat` line after the parenthesized command (which may hold spaces): state is
/// the first (field 3), utime the 12th and stime the 13th (fields 14 and 15).
pub(crate) fn stat_fields(stat: &str) -> Vec<&str> {
    stat.rsplit_once(')').map_or_else(Vec::new, |(_, rest)| rest.split_whitespace().collect())
}

/// What a stalled fleet was doing, short enough to read in a CI log: per process its threads' stacks
/// (from gdb where it is installed, identical stacks counted once) or else where each thread waits in the
/// kernel, any other workspace process (a node left over from another test on this domain would answer
/// for ours), and the end of every log.
pub fn report(out: &Path, pids: &[u32], names: &[String]) -> String {
    let mut text = String::new();
    for (pid, name) in pids.iter().zip(names) {
        let stacks = thread_stacks(*pid);
        let _ = writeln!(text, "{name} (pid {pid}), {} distinct thread stacks:", stacks.len());
        for (stack, count) in stacks {
            let _ = writeln!(text, "  {count} x {stack}");
        }
    }
    let others: Vec<String> = std::fs::read_dir("/proc")
        .map_or_else(|_| Vec::new(), |d| d.flatten().collect())
        .into_iter()
        .filter(|e| e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()).is_some_and(|p| !pids.contains(&p)))
        .filter_map(|e| std::fs::read(e.path().join("cmdline")).ok())
        .map(|c| String::from_utf8_lossy(&c).replace('\0', " "))
        .filter(|c| c.contains("target/release/") && !c.contains("/deps/"))
        .collect();
    let _ = writeln!(text, "other workspace processes: {others:?}");
    for (name, keep) in names.iter().map(|n| (n, if n == "world" { 20 } else { 4 })) {
        let body = std::fs::read_to_string(out.join(format!("{name}.log"))).unwrap_or_default();
        let lines: Vec<&str> = body.lines().collect();
        // RustDDS says once when a reliable reader stops acknowledging (PATCHED.md), long before a full send
        // window floods the log's end with failed writes.
        for line in lines.iter().filter(|l| l.contains("has acknowledged nothing")).take(3) {
            let _ = writeln!(text, "{name}: {line}");
        }
        let _ = writeln!(text, "--- {name}.log, last {keep} of {} lines:", lines.len());
        for line in &lines[lines.len().saturating_sub(keep)..] {
            let _ = writeln!(text, "{line}");
        }
    }
    text
}

/// Each distinct stack of `pid`'s threads (innermost 8 function names) with how many threads share it.
fn thread_stacks(pid: u32) -> Vec<(String, usize)> {
    let gdb = std::process::Command::new("timeout")
        .args(["30", "gdb", "-p", &pid.to_string(), "-batch", "-nx", "-ex", "thread apply all bt 8"])
        .stdin(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .output();
    let mut stacks: Vec<String> = Vec::new();
    if let Some(gdb) = gdb.ok().filter(|o| o.status.success()) {
        for line in String::from_utf8_lossy(&gdb.stdout).lines() {
            if line.starts_with("Thread ") {
                stacks.push(line.rsplit_once('"').map_or("", |(head, _)| head).rsplit('"').next().unwrap_or("").into());
            } else if let (Some(stack), Some(frame)) = (stacks.last_mut(), line.strip_prefix('#')) {
                let call = frame.split_once(" in ").map_or(frame, |(_, f)| f);
                let function = call.trim_start_matches(|c: char| c.is_ascii_digit() || c == ' ');
                let _ = write!(stack, " < {}", function.split(" (").next().unwrap_or(function));
            }
        }
    } else {
        let tasks =
            std::fs::read_dir(format!("/proc/{pid}/task")).map_or_else(|_| Vec::new(), |d| d.flatten().collect());
        for task in tasks {
            let read = |f: &str| std::fs::read_to_string(task.path().join(f)).unwrap_or_default().trim().to_string();
            let stat = read("stat");
            let state = stat_fields(&stat).first().copied().unwrap_or("?").to_string();
            stacks.push(format!("{} {state} in {}", read("comm"), read("wchan")));
        }
    }
    let mut counted = std::collections::BTreeMap::<String, usize>::new();
    for stack in stacks {
        *counted.entry(stack).or_default() += 1;
    }
    counted.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn stat_fields_start_after_a_command_with_spaces_and_parentheses() {
        let fields = stat_fields("4242 (RustDDS (x) 1) S 1 2 3 4 5 6 7 8 9 10 120 30 0");
        assert_eq!((fields[0], fields[11], fields[12]), ("S", "120", "30"));
        assert!(stat_fields("no command").is_empty());
    }

    #[test]
    fn a_stall_report_names_each_thread_of_a_waiting_process() {
        let mut sleeper = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        std::thread::sleep(Duration::from_millis(200));
        let stacks = thread_stacks(sleeper.id());
        let _ = sleeper.kill();
        let _ = sleeper.wait();
        assert_eq!(stacks.iter().map(|(_, n)| n).sum::<usize>(), 1, "{stacks:?}");
        assert!(stacks[0].0.starts_with("sleep"), "{stacks:?}");
        assert!(thread_stacks(u32::MAX).is_empty());
    }
}
