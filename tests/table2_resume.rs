//! An interrupted Table II keeps its finished trials (trials.jsonl) and `resume` runs only the
//! rest, to the same table as an uninterrupted run. Its own test binary: the interrupt is
//! process-wide and would cut short any other test's episodes.

use clf::eval::{table2, Table2Options, JOURNAL};
use clf::render::SimConfig;
use clf::scene::Lighting;
use clf::servo::{Period, ServoConfig};
use serde_json::Value;

fn options(out: &std::path::Path, seed: u64) -> Table2Options {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(1.0 / 35.0);
    Table2Options {
        siamese: None,
        vanilla: None,
        siamese_fine: None,
        vanilla_fine: None,
        trials: 6,
        lighting: vec![Lighting::Day, Lighting::Night],
        seed,
        starts: clf::servo::StartDistribution::Paper,
        config: cfg,
        sim: SimConfig::default(),
        sim_views_binding: false,
        out: out.to_path_buf(),
        threads: 1,
        progress: false,
        thresholds: clf::servo::ThresholdChoice::Config,
        shift: clf::servo::ShiftSpec::none(),
        resume: false,
        force: false,
    }
}

/// The table as JSON without what depends on the wall clock.
fn timeless(t: &clf::eval::Table2) -> Value {
    fn strip(v: &mut Value) {
        match v {
            Value::Object(m) => {
                m.retain(|k, _| k != "rate_hz" && k != "wall_time_s" && k != "mean_rate_hz");
                m.values_mut().for_each(strip);
            }
            Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v = serde_json::to_value(t).unwrap();
    strip(&mut v);
    v
}

fn lines(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

#[test]
fn an_interrupted_table_resumes_to_the_uninterrupted_one_and_refuses_to_mix_protocols() {
    let whole_dir = tempfile::tempdir().unwrap();
    let whole = table2(&options(whole_dir.path(), 3)).unwrap();
    assert!(
        !whole_dir.path().join(JOURNAL).exists(),
        "the journal goes with the table"
    );

    // Interrupt once the first trials are in the journal (header + 2 lines).
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join(JOURNAL);
    let watcher = {
        let journal = journal.clone();
        std::thread::spawn(move || {
            while lines(&journal) < 3 {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
            clf::interrupt::request();
        })
    };
    let err = table2(&options(dir.path(), 3)).unwrap_err();
    watcher.join().unwrap();
    clf::interrupt::clear();
    let kept = match &err {
        clf::Error::Interrupted { done, total, path } => {
            assert_eq!((*total, path.as_path()), (12, journal.as_path()));
            assert!(*done >= 2 && *done < 12, "{err}");
            *done
        }
        e => panic!("not an interrupt: {e}"),
    };
    assert_eq!(lines(&journal), kept + 1, "one line per finished trial");
    assert!(!dir.path().join("table2.json").exists());
    // A kill in the middle of a line: that line is dropped on resume.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&journal)
            .unwrap();
        f.write_all(b"{\"job\": 11, \"result\": {\"trial\"")
            .unwrap();
    }

    // Without --resume the journal is refused by name; another protocol's is never mixed in.
    let e = table2(&options(dir.path(), 3)).unwrap_err().to_string();
    assert!(
        e.contains(JOURNAL) && e.contains(&format!("{kept} of 12")) && e.contains("--resume"),
        "{e}"
    );
    let mut other = options(dir.path(), 4);
    other.resume = true;
    let e = table2(&other).unwrap_err().to_string();
    assert!(
        e.contains("another protocol") && e.contains("--force"),
        "{e}"
    );

    let mut resume = options(dir.path(), 3);
    resume.resume = true;
    let resumed = table2(&resume).unwrap();
    assert_eq!(timeless(&resumed), timeless(&whole));
    assert!(!journal.exists());

    // --force starts over an interrupted table of another protocol.
    std::fs::write(&journal, "{\"protocol\": \"x\", \"jobs\": 1}\n").unwrap();
    let mut force = options(dir.path(), 3);
    force.force = true;
    assert_eq!(timeless(&table2(&force).unwrap()), timeless(&whole));
}
