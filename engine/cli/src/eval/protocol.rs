//! The evaluation protocols of thesis §8.2 (`evaluation.md` §1.3, §1.4, §2.4, §2.5), as
//! per-tracker state machines driven one frame at a time, so that all the runs on a sequence
//! share one pass over its frames (each frame is decoded once):
//!
//! * [`Run::Subsequence`]: the success-rate run. The tracker starts on the ground truth of its
//!   start frame and tracks to the end without re-initialisation. Once `E_AL` exceeds the image
//!   diagonal, or the tracker reports a failure, tracking stops (the unrecoverable-failure
//!   cut-off) and the remaining frames score [`FAILED_ERROR`].
//! * [`Run::Reinit`]: the failure-rate run from frame 0. `E_AL > 20` px (or a reported failure)
//!   is a failure; the tracker is re-initialised from ground truth 5 frames later, and the
//!   frames in between are not scored.
//! * [`Run::ResetToInit`]: the synthetic benchmark's convergence test (Baker-Matthews): every
//!   frame starts from the initial box; a frame with `E_AL > 20` px counts as a failure.
//!
//! Frames without ground truth (POT's unannotated frames) are tracked but not scored; a run
//! that should start on one starts on the next annotated frame.
use crate::error::Result;
use crate::geometry::Quad;
use crate::metrics::{alignment_error, scored_error as scored, FAILED_ERROR, REINIT_SKIP, REINIT_THRESHOLD};

/// A tracker as the protocols see it; `I` is the per-frame input.
pub trait Trial<I> {
    /// Takes the region `corners` of `input` as the template; `Ok(false)` when the tracker
    /// cannot start there (the region leaves the image, is degenerate or has no texture).
    fn start(&mut self, input: &I, corners: &Quad) -> Result<bool>;
    /// Puts the estimate back on the region it started from.
    fn reset(&mut self) -> Result<()>;
    /// Tracks into `input`: the corners, or `None` when the tracker reports a failure.
    fn step(&mut self, input: &I) -> Result<Option<Quad>>;
}

/// What one run has scored.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scores {
    /// `E_AL` of every scored frame ([`FAILED_ERROR`] for failed frames).
    pub errors: Vec<f64>,
    /// Failures counted (re-initialisation test and reset-to-init runs).
    pub failures: usize,
    /// Times the tracker could not be initialised on the ground truth (the region leaves the
    /// image, is degenerate or has no texture): a subsequence or reset-to-init run that never
    /// started (its frames score [`FAILED_ERROR`]), or a re-initialisation moved to a later
    /// frame.
    pub not_initialised: usize,
}

/// One run of one tracker over one sequence.
#[derive(Clone, Debug, PartialEq)]
pub enum Run {
    /// The success-rate run from `start` (see the module doc).
    Subsequence {
        /// The frame it starts on (moved to the next annotated frame if needed).
        start: usize,
        /// Whether it has started.
        started: bool,
        /// Whether the cut-off has stopped it.
        stopped: bool,
    },
    /// The failure-rate run from frame 0 with re-initialisation.
    Reinit {
        /// The frame it (re)starts on next, if it is not tracking.
        restart_at: Option<usize>,
    },
    /// The reset-to-init run of the synthetic benchmark.
    ResetToInit {
        /// Whether it has started (on the first annotated frame).
        started: bool,
        /// Whether the tracker could not be initialised there: every frame then fails.
        refused: bool,
    },
}

impl Run {
    /// A success-rate run starting at frame `start`.
    pub fn subsequence(start: usize) -> Self {
        Run::Subsequence { start, started: false, stopped: false }
    }

    /// A failure-rate run from frame 0.
    pub fn reinit() -> Self {
        Run::Reinit { restart_at: Some(0) }
    }

    /// A reset-to-init run.
    pub fn reset_to_init() -> Self {
        Run::ResetToInit { started: false, refused: false }
    }

    /// Processes frame `f` with its ground truth `gt`; `input` loads the frame (called only if
    /// the run needs it). `diagonal` is the image diagonal of the cut-off.
    pub fn frame<I, T: Trial<I>>(
        &mut self,
        f: usize,
        gt: Option<&Quad>,
        input: &mut dyn FnMut() -> Result<std::rc::Rc<I>>,
        diagonal: f64,
        trial: &mut T,
        scores: &mut Scores,
    ) -> Result<()> {
        match self {
            Run::Subsequence { start, started, stopped } => {
                if f < *start {
                    return Ok(());
                }
                if !*started {
                    match gt {
                        Some(g) => {
                            *started = true;
                            // A run that cannot start scores all its frames as failed.
                            *stopped = !trial.start(&*input()?, g)?;
                            scores.not_initialised += usize::from(*stopped);
                        }
                        None => *start = f + 1,
                    }
                    return Ok(());
                }
                if *stopped {
                    if gt.is_some() {
                        scores.errors.push(FAILED_ERROR);
                    }
                    return Ok(());
                }
                let corners = trial.step(&*input()?)?;
                match (corners, gt) {
                    (None, _) => {
                        *stopped = true;
                        if gt.is_some() {
                            scores.errors.push(FAILED_ERROR);
                        }
                    }
                    (Some(c), Some(g)) => {
                        let e = scored(alignment_error(Some(&c), g));
                        scores.errors.push(e);
                        *stopped = e > diagonal;
                    }
                    (Some(_), None) => {}
                }
            }
            Run::Reinit { restart_at } => {
                if let Some(r) = *restart_at {
                    if f < r {
                        return Ok(());
                    }
                    // Not annotated, or the tracker cannot start there: try the next frame.
                    *restart_at = match gt {
                        Some(g) if trial.start(&*input()?, g)? => None,
                        Some(_) => {
                            scores.not_initialised += 1;
                            Some(f + 1)
                        }
                        None => Some(f + 1),
                    };
                    return Ok(());
                }
                let corners = trial.step(&*input()?)?;
                let failed = match (corners, gt) {
                    (None, _) => true,
                    (Some(c), Some(g)) => {
                        let e = alignment_error(Some(&c), g);
                        // NaN fails too.
                        let failed = e.is_nan() || e > REINIT_THRESHOLD;
                        if !failed {
                            scores.errors.push(e);
                        }
                        failed
                    }
                    (Some(_), None) => false,
                };
                if failed {
                    scores.failures += 1;
                    *restart_at = Some(f + REINIT_SKIP);
                }
            }
            Run::ResetToInit { started, refused } => {
                if !*started {
                    if let Some(g) = gt {
                        *started = true;
                        *refused = !trial.start(&*input()?, g)?;
                        scores.not_initialised += usize::from(*refused);
                    }
                    return Ok(());
                }
                let corners = if *refused {
                    None
                } else {
                    trial.reset()?;
                    trial.step(&*input()?)?
                };
                if let Some(g) = gt {
                    let e = scored(alignment_error(corners.as_ref(), g));
                    scores.errors.push(e);
                    scores.failures += usize::from(e > REINIT_THRESHOLD);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::rc::Rc;

    use super::*;

    /// A scripted tracker: on frame `f` it returns the ground truth shifted by `offset[f]` px
    /// (`None`: reports a failure); it records where it was started.
    struct Scripted {
        offsets: Vec<Option<f64>>,
        starts: Vec<usize>,
        resets: usize,
        refuse: Vec<usize>,
    }

    impl Trial<usize> for Scripted {
        fn start(&mut self, f: &usize, _: &Quad) -> Result<bool> {
            self.starts.push(*f);
            Ok(!self.refuse.contains(f))
        }
        fn reset(&mut self) -> Result<()> {
            self.resets += 1;
            Ok(())
        }
        fn step(&mut self, f: &usize) -> Result<Option<Quad>> {
            Ok(self.offsets[*f].map(|d| Quad(gt().0.map(|c| c + glam::DVec2::new(d, 0.0)))))
        }
    }

    fn gt() -> Quad {
        Quad::from_rect(10.0, 10.0, 40.0, 30.0)
    }

    fn drive(run: &mut Run, t: &mut Scripted, annotated: &[bool], diagonal: f64) -> Scores {
        let mut s = Scores::default();
        let g = gt();
        for (f, &has_gt) in annotated.iter().enumerate().take(t.offsets.len()) {
            let mut input = || Ok(Rc::new(f));
            run.frame(f, has_gt.then_some(&g), &mut input, diagonal, t, &mut s).unwrap();
        }
        s
    }

    fn scripted(offsets: Vec<Option<f64>>) -> Scripted {
        Scripted { offsets, starts: vec![], resets: 0, refuse: vec![] }
    }

    #[test]
    fn reinit_counts_failures_and_skips_five_frames() {
        // 20 frames; frame 3 fails (25 px), frame 9 reports a failure, frame 16 is 21 px off.
        let mut o = vec![Some(1.0); 20];
        o[3] = Some(25.0);
        o[9] = None;
        o[16] = Some(21.0);
        o[5] = Some(30.0); // skipped: frames 4..8 are not tracked after the failure at 3
        let mut t = scripted(o);
        let s = drive(&mut Run::reinit(), &mut t, &[true; 20], 1e9);
        assert_eq!(s.failures, 3);
        assert_eq!(t.starts, vec![0, 8, 14]);
        // Scored: 1, 2 | 9 fails | 15 | 16 fails | (21: beyond the end) -> frames 1, 2, 15.
        assert_eq!(s.errors, vec![1.0, 1.0, 1.0]);
        // A re-initialisation due on an unannotated frame waits for the next annotated one.
        let mut o = vec![Some(0.5); 12];
        o[2] = Some(40.0);
        let mut t = scripted(o);
        let mut annotated = [true; 12];
        annotated[7] = false;
        let s = drive(&mut Run::reinit(), &mut t, &annotated, 1e9);
        assert_eq!((s.failures, t.starts.clone()), (1, vec![0, 8]));
        assert_eq!(s.errors.len(), 1 + 3);
        // A tracker that cannot start on frame 7 (say, the box leaves the image) starts on 8.
        let mut o = vec![Some(0.5); 12];
        o[2] = Some(40.0);
        let mut t = Scripted { refuse: vec![7], ..scripted(o) };
        let s = drive(&mut Run::reinit(), &mut t, &[true; 12], 1e9);
        assert_eq!((s.failures, t.starts.clone(), s.errors.len(), s.not_initialised), (1, vec![0, 7, 8], 4, 1));
    }

    #[test]
    fn subsequence_stops_at_the_diagonal_or_a_failure() {
        let mut o = vec![Some(0.5); 10];
        o[4] = Some(150.0);
        let mut t = scripted(o.clone());
        let s = drive(&mut Run::subsequence(2), &mut t, &[true; 10], 100.0);
        assert_eq!(t.starts, vec![2]);
        assert_eq!(s.errors, vec![0.5, 150.0, FAILED_ERROR, FAILED_ERROR, FAILED_ERROR, FAILED_ERROR, FAILED_ERROR]);
        // Below the diagonal it keeps going.
        let s = drive(&mut Run::subsequence(2), &mut scripted(o.clone()), &[true; 10], 200.0);
        assert_eq!(s.errors[1..], [150.0, 0.5, 0.5, 0.5, 0.5, 0.5]);
        // A reported failure stops it too; unannotated frames are tracked but not scored.
        o[4] = None;
        let mut annotated = [true; 10];
        annotated[8] = false;
        let s = drive(&mut Run::subsequence(0), &mut scripted(o), &annotated, 200.0);
        assert_eq!(s.errors, vec![0.5, 0.5, 0.5, FAILED_ERROR, FAILED_ERROR, FAILED_ERROR, FAILED_ERROR, FAILED_ERROR]);
        assert_eq!(s.failures, 0);
        // A start on an unannotated frame moves to the next annotated one.
        let mut annotated = [true; 10];
        annotated[0] = false;
        let mut t = scripted(vec![Some(0.5); 10]);
        let s = drive(&mut Run::subsequence(0), &mut t, &annotated, 200.0);
        assert_eq!((t.starts.clone(), s.errors.len()), (vec![1], 8));
        // One that cannot start scores every frame as failed.
        let mut t = Scripted { refuse: vec![3], ..scripted(vec![Some(0.5); 10]) };
        let s = drive(&mut Run::subsequence(3), &mut t, &[true; 10], 200.0);
        assert_eq!((s.errors, s.not_initialised), (vec![FAILED_ERROR; 6], 1));
    }

    #[test]
    fn reset_to_init_resets_every_frame_and_counts_large_errors() {
        let mut o = vec![Some(0.5); 6];
        o[2] = Some(20.5);
        o[3] = None;
        let mut t = scripted(o);
        let s = drive(&mut Run::reset_to_init(), &mut t, &[true; 6], 1e9);
        assert_eq!(t.resets, 5);
        assert_eq!(s.errors, vec![0.5, 20.5, FAILED_ERROR, 0.5, 0.5]);
        assert_eq!((s.failures, s.not_initialised), (2, 0));
        // A tracker that cannot be initialised (a textureless first frame) fails every frame,
        // and says so.
        let mut t = Scripted { refuse: vec![0], ..scripted(vec![Some(0.5); 6]) };
        let s = drive(&mut Run::reset_to_init(), &mut t, &[true; 6], 1e9);
        assert_eq!((s.errors, s.failures, s.not_initialised, t.resets), (vec![FAILED_ERROR; 5], 5, 1, 0));
    }
}
