//! Virtual guides for assisted teleoperation (paper §1, §5.1, §5.4): a
//! trajectory distribution turned into force feedback that pulls the operator
//! towards the mean trajectory, across it only, with a stiffness inversely
//! proportional to the distribution's standard deviation.
//!
//! * [`force`]: the [`Guide`] and its force law ([`GuideConfig`] defaults);
//! * [`protocol`]: the UDP wire format of the device endpoint;
//! * [`server`]: the UDP server ([`GuideServer`]) and a latency client
//!   ([`run_bench`]).
//!
//! ```
//! use proguide::guide::{Guide, GuideConfig, GuideInput};
//! use proguide::{Demo, FitConfig, ProMp};
//!
//! // Three 2-D demonstrations of a straight reach, offset in y.
//! let demos: Vec<Demo> = [-0.01, 0.0, 0.01]
//!     .iter()
//!     .map(|&dy| {
//!         let rows: Vec<Vec<f64>> = (0..50)
//!             .map(|i| vec![i as f64 / 49.0, 0.5 + dy])
//!             .collect();
//!         Demo::from_rows(&rows).unwrap()
//!     })
//!     .collect();
//! let promp = ProMp::fit(&demos, None, &FitConfig::default())?;
//! let guide = Guide::new(&promp, None, &GuideConfig::default())?;
//! // 5 mm above the mean at x = 0.3: pulled down, not along x.
//! let out = guide.eval(&GuideInput::at(&[0.3, 0.505])?)?;
//! let f = out.force();
//! assert!(f[1] < 0.0 && f[0].abs() < 1e-3 * f[1].abs(), "{f:?}");
//! assert!((out.phase - 0.3).abs() < 1e-3);
//! # Ok::<(), proguide::Error>(())
//! ```

pub mod force;
pub mod modal;
pub mod protocol;
pub mod server;

pub use force::{Guide, GuideConfig, GuideInput, GuideOutput};
pub use modal::{
    conditioned_guide, JoinEnd, JoinSettings, Joined, Keepout, MappedGuide, ModeCandidate,
    ModeSelect, ModeTracker, TrackedMode,
};
pub use protocol::{ErrorCode, Message};
pub use server::{
    run_bench, BenchConfig, BenchReport, GuideServer, GuideSource, ServerConfig, ServerHandle,
    ServerStats,
};
