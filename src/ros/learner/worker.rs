//! A thread of the node's fed through a bounded queue (training, recording): started with its
//! body, fed through [`Worker::sender`], and stopped by closing the queue and joining it, by
//! [`Worker::finish`] or, when the node stops by an error, on drop, so that the thread still
//! completes its work (the final checkpoint, a finished bag).

use anyhow::{Result, anyhow};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::thread::JoinHandle;

pub struct Worker<M, R> {
    sender: Option<SyncSender<M>>,
    handle: Option<JoinHandle<Result<R>>>,
    name: &'static str,
}

impl<M: Send + 'static, R: Send + 'static> Worker<M, R> {
    /// The thread `name`, running `body` on a queue of `capacity` messages.
    pub fn start(
        name: &'static str,
        capacity: usize,
        body: impl FnOnce(Receiver<M>) -> Result<R> + Send + 'static,
    ) -> Result<Self> {
        let (sender, receiver) = mpsc::sync_channel(capacity);
        let handle = std::thread::Builder::new()
            .name(format!("dac-{name}"))
            .spawn(move || body(receiver))?;
        Ok(Self {
            sender: Some(sender),
            handle: Some(handle),
            name,
        })
    }

    /// The queue's sending end (until the worker finishes).
    pub fn sender(&self) -> &SyncSender<M> {
        self.sender.as_ref().expect("sending before finish")
    }

    /// Closes the queue and waits for the thread: what its body returned, or an error if it
    /// panicked (or was joined already).
    pub fn finish(&mut self) -> Result<Result<R>> {
        drop(self.sender.take());
        let handle = self
            .handle
            .take()
            .ok_or_else(|| anyhow!("the {} thread was joined already", self.name))?;
        handle
            .join()
            .map_err(|_| anyhow!("the {} thread panicked", self.name))
    }

    /// The error the thread ended with, once it has ended (its queue is gone).
    pub fn failure(&mut self) -> anyhow::Error {
        match self.finish() {
            Ok(Err(e)) => e.context(format!("{} stopped", self.name)),
            _ => anyhow!("the {} thread stopped", self.name),
        }
    }
}

impl<M, R> Drop for Worker<M, R> {
    fn drop(&mut self) {
        drop(self.sender.take());
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}
