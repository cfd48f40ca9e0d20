//! The FFI layer. With the `simavr` feature it declares csrc/shim.c's
//! functions; without it, `Raw` is uninhabited (it can never be made, so the
//! methods are never reached) and `Raw::new` reports the missing feature.

#[repr(C)]
#[derive(Clone, Copy, Default)]
pub(crate) struct CEdge {
    pub cycle: u64,
    pub port: u8,
    pub bit: u8,
    pub high: u8,
    pub _pad: [u8; 5],
}

#[repr(C)]
#[derive(Clone, Copy, Default)]
pub(crate) struct CChange {
    pub cycle: u64,
    pub port: u8,
    pub bit: u8,
    pub high: u8,
    pub _pad: [u8; 5],
}

#[repr(C)]
#[derive(Clone, Copy, Default)]
pub(crate) struct CEintStats {
    pub vector: u8,
    pub port: u8,
    pub bit: u8,
    pub _pad: u8,
    pub byte_addr: u32,
    pub count: u64,
    pub max: u64,
    pub sum: u64,
    pub missed: u64,
}

pub(crate) const STATE_RUNNING: i32 = 0;
pub(crate) const STATE_DONE: i32 = 1;

#[cfg(feature = "simavr")]
mod imp {
    use super::*;
    use std::ffi::{CString, c_char, c_int, c_void};
    use std::ptr::NonNull;

    unsafe extern "C" {
        fn avrsim_new(elf: *const c_char, mcu: *const c_char, freq: u32, err: *mut c_char, errlen: usize) -> *mut c_void;
        fn avrsim_free(s: *mut c_void);
        fn avrsim_cycle(s: *const c_void) -> u64;
        fn avrsim_freq(s: *const c_void) -> u32;
        fn avrsim_pc(s: *const c_void) -> u32;
        fn avrsim_state(s: *mut c_void) -> c_int;
        fn avrsim_has_pin(s: *mut c_void, port: u8, bit: u8) -> c_int;
        fn avrsim_set_input(s: *mut c_void, port: u8, bit: u8, high: u8);
        fn avrsim_run_until(s: *mut c_void, target: u64, edges: *const CEdge, n: usize, consumed: *mut usize) -> c_int;
        fn avrsim_watch(s: *mut c_void, port: u8, bit: u8) -> c_int;
        fn avrsim_level(s: *mut c_void, port: u8, bit: u8) -> c_int;
        fn avrsim_changes_len(s: *const c_void) -> usize;
        fn avrsim_take_changes(s: *mut c_void, out: *mut CChange, max: usize) -> usize;
        fn avrsim_uart_len(s: *const c_void) -> usize;
        fn avrsim_take_uart(s: *mut c_void, out: *mut u8, max: usize) -> usize;
        fn avrsim_read_data(s: *mut c_void, addr: u16) -> c_int;
        fn avrsim_static_end(s: *const c_void) -> u16;
        fn avrsim_stack_low(s: *mut c_void) -> u32;
        fn avrsim_data_len(s: *const c_void) -> u32;
        fn avrsim_eint_count(s: *const c_void) -> usize;
        fn avrsim_eint_stats(s: *const c_void, i: usize, out: *mut CEintStats) -> c_int;
        fn avrsim_timer_period(s: *mut c_void, port: u8, bit: u8, start: *mut u64, cycles: *mut u64) -> c_int;
        fn avrsim_profile_start(s: *mut c_void, on_pc: u32, off_pc: u32) -> u32;
        fn avrsim_profile_read(s: *const c_void, cycles: *mut u64, visits: *mut u64, max: u32) -> u32;
    }

    /// Owns one `avrsim_t`. Every call goes through `&mut self` or `&self`;
    /// the shim keeps no global state besides simavr's logger function,
    /// which is set to the same function by every instance.
    pub(crate) struct Raw(NonNull<c_void>);

    impl Raw {
        pub fn new(elf: &str, mcu: &str, freq: u32) -> Result<Raw, String> {
            let elf = CString::new(elf).map_err(|_| "the path contains a NUL byte".to_string())?;
            let mcu_c = CString::new(mcu).map_err(|_| "the mcu name contains a NUL byte".to_string())?;
            let mut err = vec![0 as c_char; 512];
            // SAFETY: valid NUL-terminated strings; err is a writable buffer of the given size.
            let p = unsafe { avrsim_new(elf.as_ptr(), mcu_c.as_ptr(), freq, err.as_mut_ptr(), err.len()) };
            match NonNull::new(p) {
                Some(p) => Ok(Raw(p)),
                None => {
                    let bytes: Vec<u8> = err.iter().take_while(|&&c| c != 0).map(|&c| c as u8).collect();
                    Err(String::from_utf8_lossy(&bytes).into_owned())
                }
            }
        }
        fn p(&self) -> *mut c_void {
            self.0.as_ptr()
        }
        pub fn cycle(&self) -> u64 {
            unsafe { avrsim_cycle(self.p()) }
        }
        pub fn freq(&self) -> u32 {
            unsafe { avrsim_freq(self.p()) }
        }
        pub fn pc(&self) -> u32 {
            unsafe { avrsim_pc(self.p()) }
        }
        pub fn state(&self) -> i32 {
            unsafe { avrsim_state(self.p()) }
        }
        pub fn has_pin(&self, port: u8, bit: u8) -> bool {
            unsafe { avrsim_has_pin(self.p(), port, bit) != 0 }
        }
        pub fn set_input(&mut self, port: u8, bit: u8, high: bool) {
            unsafe { avrsim_set_input(self.p(), port, bit, high as u8) }
        }
        pub fn run_until(&mut self, target: u64, edges: &[CEdge]) -> (i32, usize) {
            let mut consumed = 0usize;
            // SAFETY: edges is a valid slice of repr(C) structs for the call's duration.
            let st = unsafe { avrsim_run_until(self.p(), target, edges.as_ptr(), edges.len(), &mut consumed) };
            (st, consumed)
        }
        pub fn watch(&mut self, port: u8, bit: u8) -> i32 {
            unsafe { avrsim_watch(self.p(), port, bit) }
        }
        pub fn level(&self, port: u8, bit: u8) -> i32 {
            unsafe { avrsim_level(self.p(), port, bit) }
        }
        pub fn take_changes(&mut self, out: &mut Vec<CChange>) {
            let n = unsafe { avrsim_changes_len(self.p()) };
            let start = out.len();
            out.resize(start + n, CChange::default());
            let k = unsafe { avrsim_take_changes(self.p(), out[start..].as_mut_ptr(), n) };
            out.truncate(start + k);
        }
        pub fn take_uart(&mut self, out: &mut Vec<u8>) {
            let n = unsafe { avrsim_uart_len(self.p()) };
            let start = out.len();
            out.resize(start + n, 0);
            let k = unsafe { avrsim_take_uart(self.p(), out[start..].as_mut_ptr(), n) };
            out.truncate(start + k);
        }
        pub fn read_data(&self, addr: u16) -> Option<u8> {
            let v = unsafe { avrsim_read_data(self.p(), addr) };
            u8::try_from(v).ok()
        }
        pub fn static_end(&self) -> u16 {
            unsafe { avrsim_static_end(self.p()) }
        }
        pub fn stack_low(&self) -> u32 {
            unsafe { avrsim_stack_low(self.p()) }
        }
        pub fn data_len(&self) -> u32 {
            unsafe { avrsim_data_len(self.p()) }
        }
        pub fn eint_stats(&self) -> Vec<CEintStats> {
            let n = unsafe { avrsim_eint_count(self.p()) };
            (0..n)
                .filter_map(|i| {
                    let mut s = CEintStats::default();
                    (unsafe { avrsim_eint_stats(self.p(), i, &mut s) } == 0).then_some(s)
                })
                .collect()
        }
    }

    impl Raw {
        pub fn timer_period(&self, port: u8, bit: u8) -> Option<(u64, u64)> {
            let (mut start, mut cycles) = (0u64, 0u64);
            (unsafe { avrsim_timer_period(self.p(), port, bit, &mut start, &mut cycles) } == 0).then_some((start, cycles))
        }
        /// Words profiled from now on (0: out of memory).
        pub fn profile_start(&mut self, on_pc: u32, off_pc: u32) -> u32 {
            unsafe { avrsim_profile_start(self.p(), on_pc, off_pc) }
        }
        /// (cycles, visits) per flash word; empty when never started.
        pub fn profile_read(&self) -> (Vec<u64>, Vec<u64>) {
            let n = unsafe { avrsim_profile_read(self.p(), std::ptr::null_mut(), std::ptr::null_mut(), 0) };
            let (mut cycles, mut visits) = (vec![0u64; n as usize], vec![0u64; n as usize]);
            // SAFETY: both buffers hold n words, the count passed.
            unsafe { avrsim_profile_read(self.p(), cycles.as_mut_ptr(), visits.as_mut_ptr(), n) };
            (cycles, visits)
        }
    }

    impl Drop for Raw {
        fn drop(&mut self) {
            // SAFETY: made by avrsim_new, freed exactly once here.
            unsafe { avrsim_free(self.p()) }
        }
    }

    // SAFETY: the simulator state is owned by this value alone and touched
    // only through it; simavr keeps no per-thread state.
    unsafe impl Send for Raw {}
}

#[cfg(not(feature = "simavr"))]
mod imp {
    use super::*;
    use std::convert::Infallible;

    pub(crate) struct Raw(Infallible);

    impl Raw {
        pub fn new(_elf: &str, _mcu: &str, _freq: u32) -> Result<Raw, String> {
            Err(crate::NO_FEATURE.to_string())
        }
        pub fn cycle(&self) -> u64 {
            match self.0 {}
        }
        pub fn freq(&self) -> u32 {
            match self.0 {}
        }
        pub fn pc(&self) -> u32 {
            match self.0 {}
        }
        pub fn state(&self) -> i32 {
            match self.0 {}
        }
        pub fn has_pin(&self, _port: u8, _bit: u8) -> bool {
            match self.0 {}
        }
        pub fn set_input(&mut self, _port: u8, _bit: u8, _high: bool) {
            match self.0 {}
        }
        pub fn run_until(&mut self, _target: u64, _edges: &[CEdge]) -> (i32, usize) {
            match self.0 {}
        }
        pub fn watch(&mut self, _port: u8, _bit: u8) -> i32 {
            match self.0 {}
        }
        pub fn level(&self, _port: u8, _bit: u8) -> i32 {
            match self.0 {}
        }
        pub fn take_changes(&mut self, _out: &mut Vec<CChange>) {
            match self.0 {}
        }
        pub fn take_uart(&mut self, _out: &mut Vec<u8>) {
            match self.0 {}
        }
        pub fn read_data(&self, _addr: u16) -> Option<u8> {
            match self.0 {}
        }
        pub fn static_end(&self) -> u16 {
            match self.0 {}
        }
        pub fn stack_low(&self) -> u32 {
            match self.0 {}
        }
        pub fn data_len(&self) -> u32 {
            match self.0 {}
        }
        pub fn eint_stats(&self) -> Vec<CEintStats> {
            match self.0 {}
        }
        pub fn timer_period(&self, _port: u8, _bit: u8) -> Option<(u64, u64)> {
            match self.0 {}
        }
        pub fn profile_start(&mut self, _on_pc: u32, _off_pc: u32) -> u32 {
            match self.0 {}
        }
        pub fn profile_read(&self) -> (Vec<u64>, Vec<u64>) {
            match self.0 {}
        }
    }
}

pub(crate) use imp::Raw;
