//! An empty pool falls through to the inner allocator, counted, and recovers when blocks come back.
//! Alone in its binary: it drains every class, which would starve tests running beside it.

use rtd_rt_alloc::{MAX_BLOCK, RtAlloc, enter_rt, in_pool, stats};

#[global_allocator]
static GLOBAL: RtAlloc<rtd_alloc_count::CountingAllocator> = RtAlloc::new(rtd_alloc_count::CountingAllocator);

fn inner() -> u64 {
    rtd_alloc_count::this_thread().allocations
}

#[test]
fn an_exhausted_pool_falls_through_counted_and_recovers() {
    let mut held: Vec<Box<[u8; 64]>> = Vec::with_capacity(10_000);
    let start = stats();
    let free_blocks: u64 = start.classes.iter().map(|c| u64::from(c.blocks - c.in_use)).sum();
    let _rt = enter_rt();
    let before = inner();
    // Every block of every class fits 64 bytes: the small class empties first, then the larger ones.
    for _ in 0..free_blocks {
        let b = Box::new([0x5Au8; 64]);
        assert!(in_pool(b.as_ptr()));
        held.push(b);
    }
    assert_eq!(inner() - before, 0, "the pool refused before it was empty");
    let full = stats();
    assert!(
        full.classes
            .iter()
            .all(|c| c.in_use == c.blocks && c.high_water == c.blocks)
    );
    let (last, smaller) = full.classes.split_last().unwrap();
    assert!(smaller.iter().all(|c| c.empty > 0) && last.empty == 0, "{full:?}");
    // One more: the inner allocator, counted as "pool empty".
    let spill = Box::new([0u8; 64]);
    assert!(!in_pool(spill.as_ptr()));
    assert_eq!(inner() - before, 1);
    let s = stats();
    assert_eq!(s.inner_pool_empty - start.inner_pool_empty, 1);
    assert_eq!(s.inner_too_big, start.inner_too_big);
    // Too big is its own reason.
    let big = vec![0u8; MAX_BLOCK + 1];
    assert_eq!(stats().inner_too_big - start.inner_too_big, 1);
    drop((spill, big));
    assert_eq!(stats().inner_frees - start.inner_frees, 2);
    // Blocks back (freed on another thread), and the pool serves again.
    std::thread::spawn(move || drop(held)).join().unwrap();
    let back = Box::new([1u8; 64]);
    assert!(in_pool(back.as_ptr()));
    let end = stats();
    assert_eq!(end.in_use(), start.in_use() + 1);
    eprintln!("pool after exhaustion: {end:?}");
}
