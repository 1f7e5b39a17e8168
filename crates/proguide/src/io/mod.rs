//! File formats (docs/formats.md) and atomic writes (docs/choices.md).
//!
//! * [`demos`]: demonstrations as CSV (long format), the environment-tagged
//!   JSON dataset, and NPY arrays (docs/formats.md);
//! * [`promp_json`]: ProMP JSON (docs/formats.md);
//! * [`task`]: task TOML files for `relevance` and `optimize` (docs/cli.md);
//! * [`atomic`]: atomic writes and the temporary names they use;
//! * [`text`]: bounded reads, UTF-8 with positions, JSON without duplicate keys.
//!
//! Every reader reports malformed input as an [`Error`](crate::Error) naming
//! the file and the line or field; none panics on user input.

pub mod atomic;
pub mod demos;
pub mod promp_json;
pub mod task;
pub mod text;

pub use atomic::{check_output, write_atomic, Staged};
pub use demos::{
    env_dataset_from_bytes, env_dataset_from_json, env_dataset_to_json, parse_demos_csv,
    parse_demos_csv_bytes, parse_demos_npy, read_demos, read_demos_csv, read_demos_npy,
    read_env_dataset, write_demos_csv, write_demos_npy, write_env_dataset, DemoSet, EnvDemoSet,
};
pub use promp_json::{
    orientation_ref_from_json, promp_from_bytes, promp_from_json, promp_header_from_json,
    promp_header_json, promp_to_json, read_orientation_ref, read_promp, write_promp,
    write_promp_with_ref, PrompHeader, POSE_QUAT_NAMES, PROMP_FORMAT,
};
pub use task::TaskFile;
pub use text::{parse_json, read_bytes, read_text};
