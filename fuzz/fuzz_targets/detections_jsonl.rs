#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| perception::eval::detections::fuzz(data));
