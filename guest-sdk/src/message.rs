// The buffers both guests (this crate and guest-sdk/interval) share with the host:
// `stpr_alloc` for what the host writes in, and the message of the last call for what
// it reads back. `include!`d by both, so plain items with full paths only.

std::thread_local! {
    static MESSAGE: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A buffer of `len` bytes for the host to write into (freed with the instance).
#[no_mangle]
pub extern "C" fn stpr_alloc(len: u32) -> u32 {
    let buf = vec![0u8; len as usize].into_boxed_slice();
    Box::leak(buf).as_mut_ptr() as u32
}

#[no_mangle]
pub extern "C" fn stpr_msg_ptr() -> u32 {
    MESSAGE.with(|m| m.borrow().as_ptr() as u32)
}

#[no_mangle]
pub extern "C" fn stpr_msg_len() -> u32 {
    MESSAGE.with(|m| m.borrow().len() as u32)
}

/// The message becomes these bytes, uncut (the lowering's IR: the host caps it).
fn set_message_bytes(bytes: Vec<u8>) {
    MESSAGE.with(|m| *m.borrow_mut() = bytes);
}

/// The message becomes `text`, cut in its middle to at most `MAX_MESSAGE` bytes.
fn set_message(text: &str) {
    set_message_bytes(truncate_middle(text, MAX_MESSAGE).into_bytes());
}

fn truncate_middle(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    // About 40 bytes go to the marker. Saturating: with a small `max` the tail is
    // just shorter (a wrapped subtraction here once looped for the point's whole fuel).
    let head = max / 4;
    let tail = max.saturating_sub(head + 40);
    let mut h = head;
    while !text.is_char_boundary(h) {
        h -= 1;
    }
    let mut t = text.len() - tail;
    while !text.is_char_boundary(t) {
        t += 1;
    }
    format!(
        "{}\n... [{} bytes cut] ...\n{}",
        &text[..h],
        t - h,
        &text[t..]
    )
}
