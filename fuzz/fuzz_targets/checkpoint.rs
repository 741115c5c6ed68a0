//! Any bytes given as a checkpoint either decode or fail with an error; never a panic, an
//! out-of-bounds read or an allocation sized by a corrupt header. The input gets a valid
//! checksum appended, so the fuzzer explores the header and arrays behind it (a random
//! checksum would stop almost every input at the first check).
#![no_main]
use libfuzzer_sys::fuzz_target;
use shallows::output::checkpoint::{digest, from_bytes};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let mut bytes = b"SHLWCKP1".to_vec();
    bytes.extend_from_slice(data);
    let sum = digest(&bytes);
    bytes.extend_from_slice(&sum.to_le_bytes());
    let _ = from_bytes(&bytes, Path::new("checkpoint.bin"));
});
