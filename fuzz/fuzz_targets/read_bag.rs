//! Any bytes as a lone .mcap file: the reader must return messages or an error, never panic or abort.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("aeris-fuzz-{}.mcap", std::process::id()));
    if std::fs::write(&path, data).is_ok() {
        if let Ok(bag) = aeris_bag::Bag::open(&path) {
            let _ = bag.read_all(aeris_bag::ReadMode::Strict);
            let _ = bag.read_all(aeris_bag::ReadMode::Salvage);
            let _ = aeris_bag::load_dataset(&bag, aeris_bag::ReadMode::Salvage, true);
        }
    }
});
