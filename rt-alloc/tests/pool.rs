//! The pool's rules, with the counting allocator inside: which requests it serves, frees from other
//! threads, realloc, alignment, zero size, and a multi-thread stress. Calls into the inner allocator
//! are counted per thread by `rtd_alloc_count` (`this_thread()`), so tests running in parallel do not
//! disturb each other; the pool's own counters are process-wide, so assertions on them are lower bounds.

// The tests call the allocator directly (realloc, alignment, zero size): unsafe, each block argued.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout};
use std::sync::mpsc;

use rtd_rt_alloc::{BLOCK_ALIGN, MAX_BLOCK, RtAlloc, enter_rt, in_pool, is_rt_thread, stats};

#[global_allocator]
static GLOBAL: RtAlloc<rtd_alloc_count::CountingAllocator> = RtAlloc::new(rtd_alloc_count::CountingAllocator);

/// Calls into the inner allocator this thread made so far.
fn inner() -> u64 {
    rtd_alloc_count::this_thread().allocations
}

#[test]
fn a_marked_thread_takes_small_blocks_from_the_pool_and_others_do_not() {
    assert!(rtd_alloc_count::is_installed());
    let unmarked = Box::new([7u8; 48]);
    assert!(!in_pool(unmarked.as_ptr()));
    let before = inner();
    let rt = enter_rt();
    assert!(is_rt_thread());
    let b = Box::new([1u8; 48]);
    let v = vec![2u64; 100]; // 800 bytes: the 1 KiB class
    assert!(in_pool(b.as_ptr()) && in_pool(v.as_ptr().cast()));
    assert_eq!(
        inner() - before,
        0,
        "a marked thread's small allocations reached the inner allocator"
    );
    drop((b, v));
    drop(rt);
    assert!(!is_rt_thread());
    let after = Box::new([3u8; 48]);
    assert!(!in_pool(after.as_ptr()), "an unmarked thread used the pool");
}

#[test]
fn guards_nest() {
    let a = enter_rt();
    let b = enter_rt();
    drop(a);
    assert!(is_rt_thread());
    drop(b);
    assert!(!is_rt_thread());
}

#[test]
fn blocks_freed_by_other_threads_return_to_the_pool() {
    let (tx, rx) = mpsc::channel::<Box<[u8; 200]>>();
    let freer = std::thread::spawn(move || {
        let mut n = 0u64;
        for b in rx {
            assert!(b.iter().all(|&x| x == 0xA5));
            n += 1;
        }
        n
    });
    let before = stats();
    {
        let _rt = enter_rt();
        for _ in 0..500 {
            let b = Box::new([0xA5u8; 200]);
            assert!(in_pool(b.as_ptr()));
            tx.send(b).unwrap();
        }
    }
    drop(tx);
    assert_eq!(freer.join().unwrap(), 500);
    let after = stats();
    assert!(after.pool_frees_elsewhere - before.pool_frees_elsewhere >= 500);
    assert!(after.pool_frees - before.pool_frees >= 500);
}

#[test]
fn realloc_stays_in_its_block_and_moves_out_with_the_contents() {
    let _rt = enter_rt();
    let before = inner();
    let l = Layout::from_size_align(10, 8).unwrap();
    // SAFETY: a non-zero layout; every pointer is used within its size and freed once with its layout.
    unsafe {
        let p = GLOBAL.alloc(l);
        assert!(in_pool(p));
        for i in 0..10 {
            p.add(i).write(i as u8);
        }
        let q = GLOBAL.realloc(p, l, 60);
        assert_eq!(q, p, "growing within the 64-byte block must not move");
        let r = GLOBAL.realloc(q, Layout::from_size_align(60, 8).unwrap(), 200);
        assert_ne!(r, q);
        assert!(in_pool(r));
        assert!((0..10).all(|i| r.add(i).read() == i as u8));
        assert_eq!(inner() - before, 0);
        // Past the largest block: the inner allocator, counted, contents kept.
        let big = GLOBAL.realloc(r, Layout::from_size_align(200, 8).unwrap(), MAX_BLOCK + 1);
        assert!(!in_pool(big));
        assert_eq!(inner() - before, 1);
        assert!((0..10).all(|i| big.add(i).read() == i as u8));
        // Shrinking inner memory stays with the inner allocator (counted: it is a call into it).
        let small = GLOBAL.realloc(big, Layout::from_size_align(MAX_BLOCK + 1, 8).unwrap(), 16);
        assert!(!in_pool(small));
        assert_eq!(inner() - before, 2);
        GLOBAL.dealloc(small, Layout::from_size_align(16, 8).unwrap());
    }
}

#[test]
fn alignment_up_to_a_block_is_served_and_beyond_falls_through_counted() {
    let _rt = enter_rt();
    let before = inner();
    let before_stats = stats();
    for (size, align) in [(1, 1), (8, 8), (33, 16), (64, 64), (100, 64), (1000, 32)] {
        let l = Layout::from_size_align(size, align).unwrap();
        // SAFETY: a non-zero layout, freed once with it.
        unsafe {
            let p = GLOBAL.alloc(l);
            assert!(in_pool(p), "{size}/{align}");
            assert_eq!(p as usize % BLOCK_ALIGN, 0);
            GLOBAL.dealloc(p, l);
        }
    }
    assert_eq!(inner() - before, 0);
    let l = Layout::from_size_align(32, 2 * BLOCK_ALIGN).unwrap();
    // SAFETY: as above.
    unsafe {
        let p = GLOBAL.alloc(l);
        assert!(!in_pool(p));
        assert_eq!(p as usize % (2 * BLOCK_ALIGN), 0);
        GLOBAL.dealloc(p, l);
    }
    assert_eq!(inner() - before, 1);
    let s = stats();
    assert!(s.inner_too_big > before_stats.inner_too_big);
    assert!(s.inner_frees > before_stats.inner_frees);
}

#[test]
fn zero_sized_values_allocate_nothing_and_a_zero_size_request_gets_a_block() {
    let _rt = enter_rt();
    let before = inner();
    let unit = Box::new(());
    let empty: Vec<u64> = Vec::new();
    let s = String::new();
    drop((unit, empty, s));
    assert_eq!(inner() - before, 0);
    let l = Layout::from_size_align(0, 1).unwrap();
    // SAFETY: the crate documents zero-sized requests (served like one byte); freed once with its layout.
    unsafe {
        let p = GLOBAL.alloc(l);
        assert!(!p.is_null() && in_pool(p));
        GLOBAL.dealloc(p, l);
    }
    assert_eq!(inner() - before, 0);
}

#[test]
fn alloc_zeroed_from_the_pool_is_zeroed() {
    let _rt = enter_rt();
    // Dirty a block, free it, and take it (or another) back zeroed.
    for _ in 0..4 {
        drop(Box::new([0xFFu8; 250]));
        let z = vec![0u8; 250];
        assert!(in_pool(z.as_ptr()));
        assert!(z.iter().all(|&x| x == 0));
    }
}

/// xorshift64: the stress needs cheap, reproducible choices, not good randomness.
fn next(x: &mut u64) -> u64 {
    *x ^= *x << 13;
    *x ^= *x >> 7;
    *x ^= *x << 17;
    *x
}

#[test]
fn stress_four_marked_threads_trading_blocks() {
    const THREADS: usize = 4;
    const OPS: usize = 20_000;
    let (txs, rxs): (Vec<_>, Vec<_>) = (0..THREADS).map(|_| mpsc::channel::<Vec<u8>>()).unzip();
    let workers: Vec<_> = rxs
        .into_iter()
        .enumerate()
        .map(|(i, rx)| {
            let tx = txs[(i + 1) % THREADS].clone();
            std::thread::spawn(move || {
                let _rt = enter_rt();
                let mut seed = 0x9E37_79B9_7F4A_7C15u64 ^ (i as u64 + 1);
                let mut live: Vec<Vec<u8>> = Vec::with_capacity(64);
                let check = |v: &Vec<u8>| {
                    let tag = v.first().copied().unwrap_or(0);
                    assert!(v.iter().all(|&x| x == tag), "a block was handed out twice");
                };
                for op in 0..OPS {
                    let r = next(&mut seed);
                    let size = if r.is_multiple_of(97) {
                        4000
                    } else {
                        1 + (r >> 8) as usize % MAX_BLOCK
                    };
                    let tag = (op % 251) as u8;
                    live.push(vec![tag; size]);
                    if live.len() == 64 || r.is_multiple_of(3) {
                        let v = live.swap_remove((r >> 20) as usize % live.len());
                        check(&v);
                        if r.is_multiple_of(2) {
                            // The neighbour may have finished already: then free here.
                            if let Err(back) = tx.send(v) {
                                drop(back.0);
                            }
                        }
                    }
                    while let Ok(v) = rx.try_recv() {
                        check(&v);
                    }
                }
                live.iter().for_each(check);
                drop(tx);
                rx.iter().for_each(|v| check(&v));
            })
        })
        .collect();
    drop(txs);
    for w in workers {
        w.join().unwrap();
    }
    let s = stats();
    assert!(s.pool_allocs > 0 && s.inner_too_big > 0);
    eprintln!("after the stress: {s:?}");
}
