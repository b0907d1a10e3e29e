//! Stochastic trackers of many objects as one batch, the form the composites take their layers
//! in (`composite::Layer`): a cascade such as PF + FCLK or NN + ICLK runs each layer as one
//! batch over its objects. Each object is one [`ParticleFilter`] (whose particles are
//! evaluated in parallel) or one [`NearestNeighbour`] tracker; its generator is seeded from the
//! batch's seed and the object's place in the order of additions, so a batch gives every
//! object the same corners on every run.
use super::nn::{NearestNeighbour, NnConfig};
use super::pf::{ParticleFilter, PfConfig};
use crate::batch::TrackResult;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::image::Frame;

/// What a [`StochasticBatch`] needs of its trackers.
pub trait Stochastic: Sized {
    /// The configuration, shared by the batch's objects but for the seed.
    type Config: Clone + std::fmt::Debug;
    /// Checks `cfg`.
    fn validate(cfg: &Self::Config) -> Result<()>;
    /// A tracker for `cfg` with its seed replaced by `seed`, initialised on `corners` of `frame`.
    fn start(cfg: &Self::Config, seed: u64, frame: &Frame, corners: &Quad) -> Result<Self>;
    /// The seed of `cfg`.
    fn seed(cfg: &Self::Config) -> u64;
    /// Back to the template's corners.
    fn reset(&mut self) -> Result<()>;
    /// The estimate moved to `corners`.
    fn set_corners(&mut self, corners: &Quad) -> Result<()>;
    /// One frame.
    fn update(&mut self, frame: &Frame) -> Result<TrackResult>;
    /// The last result.
    fn result(&self) -> Result<TrackResult>;
}

impl Stochastic for ParticleFilter {
    type Config = PfConfig;
    fn validate(cfg: &PfConfig) -> Result<()> {
        cfg.validate()
    }
    fn start(cfg: &PfConfig, seed: u64, frame: &Frame, corners: &Quad) -> Result<Self> {
        let mut t = ParticleFilter::new(PfConfig { seed, ..cfg.clone() })?;
        t.initialize(frame, corners)?;
        Ok(t)
    }
    fn seed(cfg: &PfConfig) -> u64 {
        cfg.seed
    }
    fn reset(&mut self) -> Result<()> {
        ParticleFilter::reset(self)
    }
    fn set_corners(&mut self, corners: &Quad) -> Result<()> {
        ParticleFilter::set_corners(self, corners)
    }
    fn update(&mut self, frame: &Frame) -> Result<TrackResult> {
        ParticleFilter::update(self, frame)
    }
    fn result(&self) -> Result<TrackResult> {
        ParticleFilter::result(self)
    }
}

impl Stochastic for NearestNeighbour {
    type Config = NnConfig;
    fn validate(cfg: &NnConfig) -> Result<()> {
        cfg.validate()
    }
    fn start(cfg: &NnConfig, seed: u64, frame: &Frame, corners: &Quad) -> Result<Self> {
        let mut t = NearestNeighbour::new(NnConfig { seed, ..cfg.clone() })?;
        t.initialize(frame, corners)?;
        Ok(t)
    }
    fn seed(cfg: &NnConfig) -> u64 {
        cfg.seed
    }
    fn reset(&mut self) -> Result<()> {
        NearestNeighbour::reset(self)
    }
    fn set_corners(&mut self, corners: &Quad) -> Result<()> {
        NearestNeighbour::set_corners(self, corners)
    }
    fn update(&mut self, frame: &Frame) -> Result<TrackResult> {
        NearestNeighbour::update(self, frame)
    }
    fn result(&self) -> Result<TrackResult> {
        NearestNeighbour::result(self)
    }
}

/// Handle of an object in a [`StochasticBatch`]; stale handles are detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StochasticId {
    slot: u32,
    generation: u32,
}

impl std::fmt::Display for StochasticId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "stochastic tracker #{}.{}", self.slot, self.generation)
    }
}

/// One slot: its generation and, while occupied, the object's tracker.
struct Slot<T> {
    generation: u32,
    tracker: Option<T>,
}

/// A stochastic tracker per object, all with one configuration.
pub struct StochasticBatch<T: Stochastic> {
    cfg: T::Config,
    slots: Vec<Slot<T>>,
    free: Vec<u32>,
    /// Objects added so far (each one's seed offset).
    added: u64,
}

/// Particle filters of many objects.
pub type ParticleBatch = StochasticBatch<ParticleFilter>;
/// Nearest-neighbour trackers of many objects.
pub type NearestBatch = StochasticBatch<NearestNeighbour>;

impl<T: Stochastic> StochasticBatch<T> {
    /// An empty batch for `cfg` (checked).
    pub fn new(cfg: T::Config) -> Result<Self> {
        T::validate(&cfg)?;
        Ok(Self { cfg, slots: Vec::new(), free: Vec::new(), added: 0 })
    }

    /// The configuration.
    pub fn config(&self) -> &T::Config {
        &self.cfg
    }

    /// Adds an object whose template is the region `corners` of `frame` (the errors of the
    /// tracker's initialisation).
    pub fn add(&mut self, frame: &Frame, corners: &Quad) -> Result<StochasticId> {
        // (The seeds of successive objects are far apart in the generator's seed space.)
        let seed = T::seed(&self.cfg).wrapping_add(self.added.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let tracker = T::start(&self.cfg, seed, frame, corners)?;
        self.added += 1;
        let slot = match self.free.pop() {
            Some(s) => s,
            None => {
                self.slots.push(Slot { generation: 0, tracker: None });
                (self.slots.len() - 1) as u32
            }
        };
        let s = &mut self.slots[slot as usize];
        s.generation = s.generation.wrapping_add(1);
        s.tracker = Some(tracker);
        Ok(StochasticId { slot, generation: s.generation })
    }

    fn tracker(&mut self, id: StochasticId) -> Result<&mut T> {
        self.slots
            .get_mut(id.slot as usize)
            .filter(|s| s.generation == id.generation)
            .and_then(|s| s.tracker.as_mut())
            .ok_or_else(|| unknown(id))
    }

    /// Removes an object.
    pub fn remove(&mut self, id: StochasticId) -> Result<()> {
        self.tracker(id)?;
        self.slots[id.slot as usize].tracker = None;
        self.free.push(id.slot);
        Ok(())
    }

    /// Puts an object back at its template's corners.
    pub fn reset(&mut self, id: StochasticId) -> Result<()> {
        self.tracker(id)?.reset()
    }

    /// Puts an object's estimate at `corners`.
    pub fn set_corners(&mut self, id: StochasticId, corners: &Quad) -> Result<()> {
        self.tracker(id)?.set_corners(corners)
    }

    /// Tracks every object into `frame`.
    pub fn update(&mut self, frame: &Frame) -> Result<()> {
        for t in self.slots.iter_mut().filter_map(|s| s.tracker.as_mut()) {
            t.update(frame)?;
        }
        Ok(())
    }

    /// An object's last result.
    pub fn result(&self, id: StochasticId) -> Result<TrackResult> {
        self.slots
            .get(id.slot as usize)
            .filter(|s| s.generation == id.generation)
            .and_then(|s| s.tracker.as_ref())
            .ok_or_else(|| unknown(id))?
            .result()
    }
}

impl<T: Stochastic> std::fmt::Debug for StochasticBatch<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let live = self.slots.iter().filter(|s| s.tracker.is_some()).count();
        f.debug_struct("StochasticBatch").field("cfg", &self.cfg).field("objects", &live).finish()
    }
}

fn unknown(id: StochasticId) -> Error {
    Error::Config(format!("unknown {id} (removed, or of another batch)"))
}
