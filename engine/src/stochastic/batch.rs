//! Particle filters of many objects as one batch, the form the composites take their layers
//! in (`composite::Layer`): a cascade such as PF + FCLK runs each layer as one batch over its
//! objects. Each object is a [`ParticleFilter`] whose particles are evaluated in parallel; its
//! generator is seeded from the batch's seed and the object's place in the order of additions,
//! so a batch gives every object the same corners on every run.
use super::pf::{ParticleFilter, PfConfig};
use crate::batch::TrackResult;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::image::Frame;

/// Handle of an object in a [`ParticleBatch`]; stale handles are detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ParticleId {
    slot: u32,
    generation: u32,
}

impl std::fmt::Display for ParticleId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "particle filter #{}.{}", self.slot, self.generation)
    }
}

/// One slot: its generation and, while occupied, the object's filter.
struct Slot {
    generation: u32,
    filter: Option<ParticleFilter>,
}

/// A particle filter per object, all with one configuration.
pub struct ParticleBatch {
    cfg: PfConfig,
    slots: Vec<Slot>,
    free: Vec<u32>,
    /// Objects added so far (each one's seed offset).
    added: u64,
}

impl ParticleBatch {
    /// An empty batch for `cfg` (checked).
    pub fn new(cfg: PfConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self { cfg, slots: Vec::new(), free: Vec::new(), added: 0 })
    }

    /// The configuration.
    pub fn config(&self) -> &PfConfig {
        &self.cfg
    }

    /// Adds an object whose template is the region `corners` of `frame` (the errors of
    /// [`ParticleFilter::initialize`]).
    pub fn add(&mut self, frame: &Frame, corners: &Quad) -> Result<ParticleId> {
        // (The seeds of successive objects are far apart in the generator's seed space.)
        let seed = self.cfg.seed.wrapping_add(self.added.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let mut filter = ParticleFilter::new(PfConfig { seed, ..self.cfg.clone() })?;
        filter.initialize(frame, corners)?;
        self.added += 1;
        let slot = match self.free.pop() {
            Some(s) => s,
            None => {
                self.slots.push(Slot { generation: 0, filter: None });
                (self.slots.len() - 1) as u32
            }
        };
        let s = &mut self.slots[slot as usize];
        s.generation = s.generation.wrapping_add(1);
        s.filter = Some(filter);
        Ok(ParticleId { slot, generation: s.generation })
    }

    fn filter(&mut self, id: ParticleId) -> Result<&mut ParticleFilter> {
        self.slots
            .get_mut(id.slot as usize)
            .filter(|s| s.generation == id.generation)
            .and_then(|s| s.filter.as_mut())
            .ok_or_else(|| unknown(id))
    }

    /// Removes an object.
    pub fn remove(&mut self, id: ParticleId) -> Result<()> {
        self.filter(id)?;
        self.slots[id.slot as usize].filter = None;
        self.free.push(id.slot);
        Ok(())
    }

    /// Puts an object's particles back at its template's state ([`ParticleFilter::reset`]).
    pub fn reset(&mut self, id: ParticleId) -> Result<()> {
        self.filter(id)?.reset()
    }

    /// Puts an object's particles at `corners` ([`ParticleFilter::set_corners`]).
    pub fn set_corners(&mut self, id: ParticleId, corners: &Quad) -> Result<()> {
        self.filter(id)?.set_corners(corners)
    }

    /// Tracks every object into `frame`.
    pub fn update(&mut self, frame: &Frame) -> Result<()> {
        for f in self.slots.iter_mut().filter_map(|s| s.filter.as_mut()) {
            f.update(frame)?;
        }
        Ok(())
    }

    /// An object's last result.
    pub fn result(&self, id: ParticleId) -> Result<TrackResult> {
        self.slots
            .get(id.slot as usize)
            .filter(|s| s.generation == id.generation)
            .and_then(|s| s.filter.as_ref())
            .ok_or_else(|| unknown(id))?
            .result()
    }
}

impl std::fmt::Debug for ParticleBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let live = self.slots.iter().filter(|s| s.filter.is_some()).count();
        f.debug_struct("ParticleBatch").field("cfg", &self.cfg).field("objects", &live).finish()
    }
}

fn unknown(id: ParticleId) -> Error {
    Error::Config(format!("unknown {id} (removed, or of another batch)"))
}
