//! A value shared between the main loop and interrupt handlers.

use core::cell::UnsafeCell;

/// Reads and writes are volatile; multi-byte values are read by the main
/// loop inside `interrupt::free`, and written by one side only.
pub struct Shared<T>(UnsafeCell<T>);

// SAFETY: single core; every access is volatile and the protocol above
// (one writer, critical sections for multi-byte reads) avoids torn values.
unsafe impl<T> Sync for Shared<T> {}

impl<T: Copy> Shared<T> {
    pub const fn new(v: T) -> Self {
        Self(UnsafeCell::new(v))
    }

    #[inline(always)]
    pub fn get(&self) -> T {
        // SAFETY: the pointer is valid for the program's life.
        unsafe { core::ptr::read_volatile(self.0.get()) }
    }

    #[inline(always)]
    pub fn set(&self, v: T) {
        // SAFETY: as above.
        unsafe { core::ptr::write_volatile(self.0.get(), v) }
    }

    /// The cell's address, for a buffer the ISR reads in place.
    pub fn as_ptr(&self) -> *mut T {
        self.0.get()
    }
}
