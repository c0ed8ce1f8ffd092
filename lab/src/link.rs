//! One server session and its client over a simulated link in virtual time
//! (the real sans-IO replication code of `crumple_shared::session`, no
//! sockets): the server's half of a tick and the client's half are separate
//! calls, so that an experiment can time the server's work alone.

use crumple_shared::session::sim_link::{Impairment, SimPipe};
use crumple_shared::session::{
    Channel, ClientSession, ServerEvent, ServerSession, SessionParams, SharedDeltas,
};
use crumple_shared::world::{CarId, World};

/// One server-client pair over a simulated link (20 ms each way, and the
/// loss it is made with).
pub(crate) struct Link {
    pub(crate) server: ServerSession,
    pub(crate) client: ClientSession,
    down: SimPipe,
    up: SimPipe,
}

impl Link {
    /// Client `id` (its pipes are seeded from it), not yet connected, over
    /// a link that loses a fraction `loss` of the datagrams each way.
    pub(crate) fn new(id: u32, params: SessionParams, loss: f64) -> Self {
        let link = Impairment {
            loss,
            ..Impairment::NONE
        };
        Self {
            server: ServerSession::new(id, params),
            client: ClientSession::new(String::new()),
            down: SimPipe::new(link, 2 * u64::from(id) + 1),
            up: SimPipe::new(link, 2 * u64::from(id) + 2),
        }
    }

    /// The server's half of a tick: what arrived from the client, the hello
    /// accepted, this tick's state queued and handed to the link.
    pub(crate) fn serve(&mut self, world: &World, deltas: &mut SharedDeltas, now_ms: u64) {
        for t in self.up.deliver(now_ms) {
            // The client is ours and honest; a refusal would show as missing
            // convergence.
            let _ = match t.channel {
                Channel::Stream => self.server.handle_stream(&t.bytes),
                Channel::Datagram => self.server.handle_datagram(now_ms, &t.bytes),
            };
        }
        while let Some(e) = self.server.poll_event() {
            if let ServerEvent::Hello { .. } = e {
                self.server.accept(None, world);
            }
        }
        self.server.on_tick(world, deltas);
        while let Some(t) = self.server.poll_transmit(1200) {
            self.down.send(now_ms, t);
        }
    }

    /// The client's half: what arrived applied, its acks sent back.
    pub(crate) fn receive(&mut self, now_ms: u64) {
        for t in self.down.deliver(now_ms) {
            let _ = match t.channel {
                Channel::Stream => self.client.handle_stream(&t.bytes),
                Channel::Datagram => self.client.handle_datagram(&t.bytes),
            };
        }
        while self.client.poll_event().is_some() {}
        while let Some(t) = self.client.poll_transmit(1200) {
            self.up.send(now_ms, t);
        }
    }

    /// Both halves.
    pub(crate) fn exchange(&mut self, world: &World, deltas: &mut SharedDeltas, now_ms: u64) {
        self.serve(world, deltas, now_ms);
        self.receive(now_ms);
    }

    /// Whether the client holds every car's damage as the server has it.
    pub(crate) fn converged(&self, world: &World) -> bool {
        (0..world.car_count() as u32).all(|i| {
            let server = world.damage(CarId(i)).map(|d| d.digest()).ok();
            server.is_some() && self.client.cars().get(&i).map(|c| c.digest) == server
        })
    }
}
