//! Handles: a C program holds a number, never a pointer into Rust memory. Each kind of object
//! lives in a registry (id → object behind its own lock); ids come from one counter and are
//! never reused, so a freed handle, a handle of the other kind, a zeroed or made-up one is
//! recognised and rejected (`REGTRACK_INVALID_HANDLE`) instead of being dereferenced.
//!
//! A call on a handle takes the registry's read lock only to clone the object's `Arc`, then
//! locks that object alone: calls on different handles run in parallel, calls on one handle
//! from several threads run one after the other, and a handle freed while another thread uses
//! it is dropped when that call returns.
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, RwLock};

use crate::error::{Fail, REGTRACK_INTERNAL_ERROR, REGTRACK_INVALID_HANDLE};

/// Source of every handle's id (0 is never given out: a zeroed handle is invalid).
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// The live objects of one kind.
pub(crate) struct Registry<T> {
    kind: &'static str,
    map: RwLock<Option<HashMap<u64, Arc<Mutex<T>>>>>,
}

impl<T> Registry<T> {
    /// An empty registry for objects called `kind` in messages.
    pub const fn new(kind: &'static str) -> Self {
        Self { kind, map: RwLock::new(None) }
    }

    /// Registers `object` and returns its new id.
    pub fn insert(&self, object: T) -> u64 {
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        let mut map = self.map.write().unwrap_or_else(|p| p.into_inner());
        map.get_or_insert_with(HashMap::new).insert(id, Arc::new(Mutex::new(object)));
        id
    }

    /// Drops object `id` (once no call is using it).
    pub fn remove(&self, id: u64) -> Result<(), Fail> {
        let mut map = self.map.write().unwrap_or_else(|p| p.into_inner());
        match map.as_mut().and_then(|m| m.remove(&id)) {
            Some(_) => Ok(()),
            None => Err(self.invalid(id)),
        }
    }

    /// Runs `f` on object `id`, holding its lock.
    pub fn with<R>(&self, id: u64, f: impl FnOnce(&mut T) -> Result<R, Fail>) -> Result<R, Fail> {
        let object = {
            let map = self.map.read().unwrap_or_else(|p| p.into_inner());
            map.as_ref().and_then(|m| m.get(&id)).cloned().ok_or_else(|| self.invalid(id))?
        };
        let mut guard: MutexGuard<'_, T> = object.lock().map_err(|_| {
            Fail::new(
                REGTRACK_INTERNAL_ERROR,
                format!("{} handle {id} is unusable after an earlier internal error; free it", self.kind),
            )
        })?;
        f(&mut guard)
    }

    fn invalid(&self, id: u64) -> Fail {
        Fail::new(
            REGTRACK_INVALID_HANDLE,
            format!("{id} is not a live {} handle (freed, never created, or of another kind)", self.kind),
        )
    }
}
