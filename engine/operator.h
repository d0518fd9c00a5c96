/// @file
/// @brief The whole contract between the engine and an operator. Operators never see threads,
/// queues, budgets or files they did not ask for; the engine never sees what a chunk means.
///
/// Life of a (node, stream) pair, driven by the engine:
///   open(info) once → process(chunk) for every chunk of the stream, in sequence order for Serial
///   operators, in any order and concurrently for Parallel ones → close() once, after the last
///   process() returned. One Operator instance exists per (node, stream), so per-stream state
///   needs no locking in Serial operators. Sources produce streams instead of consuming them.
#pragma once

#include "engine/atomic_file.h"
#include "engine/chunk.h"
#include "engine/file_identity.h"
#include "engine/params.h"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

/// How the engine may call process(). Parallel: a pure function of (chunk, params), any order,
/// concurrently on one instance (so process() must not mutate members). Serial: one call at a time,
/// in sequence order (for operators that hold state or write files). ParallelOrdered: process()
/// runs as for Parallel, and every payload it emits then goes through release() on the same
/// instance, one call at a time, in input order: the costly, pure part of the work runs on every
/// core, and release() keeps what needs order (ranks running over a stream, sub-streams created
/// in a deterministic order). Such an operator may create sub-streams and be a checkpoint node,
/// from release() only.
enum class Concurrency { Parallel, Serial, ParallelOrdered };

/// "parallel", "serial" or "ordered" (as `rangeflow ops` and `plan` show it).
inline std::string_view concurrencyName(Concurrency c) {
    return c == Concurrency::Parallel ? "parallel" : c == Concurrency::Serial ? "serial" : "ordered";
}

/// How a node's input streams map to the streams its operator sees.
/// - PerStream: one operator instance per input stream (the default).
/// - BySubstreamName: after everything upstream has finished, input streams are grouped by the
///   last component of their name ("scan_a/voxel_1_2_3" → "voxel_1_2_3"); each group becomes one
///   stream named after the group, whose chunks are the members' chunks, member after member in
///   ascending member-name order, each member's in its own order. Used to bring every scan's
///   shard of one big voxel together.
/// - All: the same, with one group holding every input stream, named "all".
/// Until upstream has finished, gathered input waits in spillable queues.
enum class Gather { PerStream, BySubstreamName, All };

/// A named, typed port. Checked when the graph loads: an edge joins an output and an input of the
/// same kind. A node's first output port carries its streams; further output ports carry
/// sub-streams only (Emitter::emitToSubstreamOn), and a consumer takes one with
/// `inputs: [node.port]`. Each output port's streams reach that port's consumers only.
struct PortSpec {
    std::string_view name;
    ChunkKind kind;
};

/// Everything `rangeflow ops`, `plan` and the graph loader need to know about an operator.
struct OperatorSpec {
    std::string_view op;       ///< YAML name, == file stem: "subsample"
    std::string_view summary;  ///< one line, shown by `rangeflow ops`
    std::vector<PortSpec> inputs, outputs;  ///< a source has no inputs, a sink no outputs
    std::vector<ParamSpec> params;
    Concurrency concurrency = Concurrency::Parallel;
    Gather gather = Gather::PerStream;
    /// Its outputs are sub-streams only (emitToSubstream), so every input stream ends at this
    /// node, also one that fed no sub-stream at all (a scan with no point in the grid).
    bool makesSubstreams = false;
    /// If set, runs once at the end of every run whose graph has a node of this op, with the
    /// run's work directory, among the Context::atRunEnd finishers (keyed "<op>: every run"), also
    /// when no stream opened at any such node: e.g. a resumed run whose units were all journaled
    /// finishes what the killed run left in the work directory. Not after a kill; one that throws
    /// fails the run with its message.
    std::function<void(const std::filesystem::path& workDir)> atEveryRunEnd = nullptr;
};

/// What a stream is: its engine-assigned id, a human name (scan name), and a domain header the
/// engine carries without reading (e.g. the scan's size and scanner pose).
struct StreamInfo {
    std::uint32_t id = 0;
    std::string name;
    PayloadPtr header;                 ///< may be null; operators downcast to their header type
    std::uint64_t expectedChunks = 0;  ///< for progress and ETA; 0 = unknown
    std::uint64_t expectedPoints = 0;  ///< for progress and ETA; 0 = unknown
    /// Sources: what identifies this stream's input, for reruns (e.g. the file's absolute path,
    /// size and modification time); empty = its work is never reused.
    std::string sourceIdentity;
    /// Gathered streams only: the members' names and headers, in the order their chunks come.
    /// `header` is then the first member's header.
    std::vector<std::string> memberNames;
    std::vector<PayloadPtr> memberHeaders;
};

/// Where an operator sends its results. Output chunks belong to the stream being processed; the
/// engine numbers them. May block briefly (it spills when memory is short) but never fails for
/// lack of memory.
class Emitter {
public:
    virtual ~Emitter() = default;
    /// Sends one payload downstream (to every consumer of this node).
    virtual void emit(PayloadPtr payload) = 0;
    /// Sends one payload on a sub-stream of the stream being processed, creating it on first use
    /// (e.g. one stream per (scan, voxel)). Payloads with the same `name` go to the same
    /// sub-stream, in emission order; `header` becomes the sub-stream's StreamInfo::header (only
    /// the first emission's counts). Downstream nodes see each sub-stream as a stream of its own,
    /// named "<parent>/<name>", opened and closed once; all sub-streams of a stream close when it
    /// closes. A stream that fed sub-streams but got no chunk of its own ends at this node:
    /// downstream nodes never see it. Only Serial operators, and ParallelOrdered ones from
    /// release(), may create sub-streams, so creation order is deterministic.
    /// @throw std::logic_error from emitters that do not support it (Parallel operators, and
    /// ParallelOrdered ones in process()).
    void emitToSubstream(const std::string& name, PayloadPtr header, PayloadPtr payload) {
        emitToSubstreamOn(0, name, std::move(header), std::move(payload));
    }
    /// The same, on output port `port` (an index into OperatorSpec::outputs): the sub-stream
    /// reaches the consumers of that port only. A sub-stream's name is unique per port. Emitting
    /// on a port that has no consumers (Context::isOutputConnected) costs its delivery only, but
    /// operators should not compute what nobody takes.
    /// @throw std::logic_error for a port the operator does not declare, and from emitters that do
    /// not support sub-streams (Parallel operators).
    virtual void emitToSubstreamOn(std::size_t port, const std::string& name, PayloadPtr header,
                                   PayloadPtr payload) {
        (void)port, (void)name, (void)header, (void)payload;
        throw std::logic_error("this emitter cannot create sub-streams (only serial operators, and ordered ones "
                               "from release(), can)");
    }
    /// Adds n to a named per-node counter shown in metrics (e.g. "nan_pixels").
    virtual void count(std::string_view counter, std::uint64_t n) = 0;
    /// Raises a named per-node counter to at least n: a maximum over the node's streams (e.g. the
    /// largest error of any voxel), shown in metrics with the counters. A name is either counted
    /// or raised, never both.
    /// @throw std::logic_error from emitters that keep no counters of their own.
    virtual void countMax(std::string_view counter, std::uint64_t n) {
        (void)counter, (void)n;
        throw std::logic_error("this emitter keeps no maxima");
    }
    /// Tells the engine that a final output file of this stream is complete and durable (after
    /// its atomic rename), so a rerun can check it and skip the work that made it. `content`, if
    /// the operator knows it (AtomicFile::commit() returns it), spares the engine reading the
    /// file back to sum it for the journal.
    virtual void recordOutput(const std::filesystem::path& path,
                              std::optional<FileContent> content = std::nullopt) {
        (void)path, (void)content;
    }
    /// Hands over a file written completely but not committed: the engine makes it durable and
    /// publishes it (AtomicFile::commit()'s steps) off the worker threads, the directory fsync
    /// shared with other files renamed there, and records it as recordOutput() does with the
    /// content summed as it was written. The stream's unit is journaled only once the file is
    /// durable under its final name; a failure to commit fails the run, naming the file. Here
    /// (emitters outside a run): commits it now and records it.
    /// @throw RuntimeError if an earlier commit of the run failed (the file is then dropped).
    virtual void commitOutput(std::unique_ptr<AtomicFile> file) {
        const std::optional<FileContent> content = file->commit();
        recordOutput(file->finalPath(), content);
    }
};

/// A FIFO of payloads for state an operator holds between calls (a barrier holds a whole scan).
/// Its bytes are accounted against the memory budget and spill to disk in order when memory is
/// short, so holding more than the budget is fine. Not thread-safe: use from Serial operators.
class HoldBuffer {
public:
    virtual ~HoldBuffer() = default;
    virtual void push(PayloadPtr payload) = 0;
    /// The oldest payload (read back from disk if it was spilled), or null when empty.
    /// @throw RuntimeError if a spilled block fails its checksum.
    virtual PayloadPtr pop() = 0;
    /// The payload `index` places after the oldest (0: what pop() would return), or null when
    /// fewer are held; it stays held. A spilled payload is read back from disk on every call and
    /// stays on disk, so an operator that needs its state twice reads it twice instead of
    /// pushing it again (which would write it a second time). What it returns is the caller's
    /// to account, as for pop(); pop() must not take the entry while a read() of it runs.
    /// @throw RuntimeError if a spilled block fails its checksum.
    virtual PayloadPtr read(std::size_t index) = 0;
    virtual std::size_t size() const = 0;
};

/// Engine services available to an operator while it opens a stream.
class Context {
public:
    virtual ~Context() = default;
    virtual const std::string& nodeId() const = 0;
    /// Preferred rows per tile for row-band sources; engine picks from the budget when the graph
    /// or CLI does not set one.
    virtual int tileRows() const = 0;
    /// Bytes a tile should be near when tileRows() leaves it to the source (e.g. 4 MiB).
    virtual std::size_t tileBytesTarget() const = 0;
    /// The run's work directory (spill files, journal, temporaries).
    virtual const std::filesystem::path& workDir() const = 0;
    /// A new accounted, spillable FIFO owned by the caller.
    virtual std::unique_ptr<HoldBuffer> makeHoldBuffer() = 0;
    /// The accounted memory budget of the whole run, for operators that size their own working
    /// state (they must keep it within closeWorkingBytes() / workingBytes()).
    virtual std::uint64_t budgetBytes() const = 0;
    /// Whether any node takes output port `port` (an index into OperatorSpec::outputs) of this
    /// node, so that an operator computes a port's data only when something consumes it. Fixed
    /// for a graph, and part of the node's journal key, so checkpoints stay faithful.
    /// Contexts outside a graph (tests, `plan`) say the first port only.
    virtual bool isOutputConnected(std::size_t port) const { return port == 0; }
    /// Has `finish` run once when the run ends, for work over all the streams of a node (e.g.
    /// one index file that lists every file its streams wrote, written once instead of after
    /// every stream): after the last stream closed, and also after a failure or a clean stop
    /// (for what was completed); not after a kill, so what it writes must be recoverable from
    /// what the streams left. A key already registered is ignored, so each stream may register
    /// the same one. Finishers run one at a time, in key order, outside any job; one that throws
    /// fails the run with its message.
    virtual void atRunEnd(const std::string& key, std::function<void()> finish) = 0;
    /// How many bodies forEachIndex() may run at once: the run's worker threads. An operator that
    /// spreads its work sizes its working memory (closeWorkingBytes()) by it.
    virtual int workers() const { return 1; }
    /// Runs body(k) for every k in [0, count) and returns when all have: on up to workers() of
    /// the run's threads at once, in no particular order, so each body must only write its own
    /// result (a slot k of a vector sized before). For the independent items of one job (the
    /// pairs of one registration): the job holds its memory reservation throughout. The first
    /// exception a body throws is rethrown here once the bodies running then have returned;
    /// bodies not started by then are not run.
    virtual void forEachIndex(std::size_t count, const std::function<void(std::size_t)>& body) {
        for (std::size_t k = 0; k < count; ++k) body(k);
    }
    /// For one long job whose chunks say nothing of how far it is (a registration at close(),
    /// minutes of pairs): `done` of `planned` steps, each a `name` (a string literal, e.g.
    /// "pairs"), shown beside the node's line while the run works. Any thread may call it.
    virtual void reportSteps(std::uint64_t done, std::uint64_t planned, const char* name) {
        (void)done;
        (void)planned;
        (void)name;
    }
};

/// A transform or sink node (it has inputs).
class Operator {
public:
    virtual ~Operator() = default;

    /// Once per stream, before any chunk: check params against what upstream sends, say what we
    /// send. @throw ParamError naming the parameter and the valid range.
    virtual StreamInfo open(const StreamInfo& in, Context& ctx) {
        (void)ctx;
        return in;
    }

    /// Rows of context needed above and below each row-band chunk; the engine supplies them by
    /// asking the payload's RowBand interface. 0 = none.
    virtual int haloRows() const { return 0; }

    /// Most bytes held between calls (in hold buffers), for `plan`; the budget enforces it anyway.
    virtual std::size_t heldBytesBound(const StreamInfo& in) const {
        (void)in;
        return 0;
    }

    /// Bytes one process() call may allocate for what it emits plus its temporaries. The engine
    /// reserves this before calling, so keep it an upper bound. Default: the input's size.
    virtual std::size_t workingBytes(const Chunk& in) const { return in.bytes(); }

    /// Bytes close() may allocate beyond what hold buffers hold; reserved before close() runs.
    virtual std::size_t closeWorkingBytes() const { return 0; }

    /// One chunk in, zero or more out.
    virtual void process(const Chunk& in, Emitter& out) = 0;

    /// ParallelOrdered operators: each payload process() emitted, one call at a time and in
    /// input order (while process() may run on later chunks); what it emits goes downstream.
    /// The payload's bytes stay reserved until release() returns, so it may turn them into
    /// what it emits. Default: sends it on unchanged.
    virtual void release(PayloadPtr partial, Emitter& out) { out.emit(std::move(partial)); }
    /// The stream has ended: emit what is still held, finish files.
    virtual void close(Emitter& out) { (void)out; }
};

/// Makes the chunks of one stream, one call at a time, in order.
class StreamProducer {
public:
    virtual ~StreamProducer() = default;
    /// Emits the next chunk (or a few). @return false once the stream is complete (after which
    /// it is not called again).
    virtual bool produce(Emitter& out) = 0;
};

/// A node without inputs. Discovers its streams before any work (so bad inputs fail early), then
/// produces each stream; different streams may be produced concurrently.
class Source {
public:
    virtual ~Source() = default;
    /// Opens and checks every input; ids are assigned by the engine (leave 0).
    /// @throw InputError for a malformed or missing input.
    virtual std::vector<StreamInfo> discover(Context& ctx) = 0;
    /// Most bytes one produce() call emits, so the engine can reserve it first.
    virtual std::size_t chunkBytesBound(const StreamInfo& stream, Context& ctx) const = 0;
    virtual std::unique_ptr<StreamProducer> openStream(const StreamInfo& stream, Context& ctx) = 0;
    /// The stream's input identity as it is now (same form as StreamInfo::sourceIdentity), asked
    /// by the engine after the stream's work finished: a difference means the input changed
    /// while it was read, and the run reports it instead of journaling the result.
    virtual std::string currentIdentity(const StreamInfo& stream) const {
        return stream.sourceIdentity;
    }
};

/// Implemented by payloads that are a band of consecutive rows of a larger 2-D grid (image tiles),
/// so the engine can hand an operator that asks for haloRows() a band with context rows.
class RowBand {
public:
    virtual ~RowBand() = default;
    /// Global index of the band's first own (non-halo) row.
    virtual std::int64_t firstRow() const = 0;
    /// Own rows in this band (halo rows not counted).
    virtual int rowCount() const = 0;
    /// Rows in the whole grid (so the engine knows where the border is).
    virtual std::int64_t gridRows() const = 0;
    /// A copy of this band with `halo` rows above and below taken from its neighbours, clipped at
    /// the grid's border. `above` are the bands just before this one in order (nearest last),
    /// `below` the ones just after (nearest first); together they hold at least `halo` rows where
    /// the grid has them.
    virtual PayloadPtr withHalo(const std::vector<const Payload*>& above,
                                const std::vector<const Payload*>& below, int halo) const = 0;
};

} // namespace rf
