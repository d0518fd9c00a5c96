/// @file
/// @brief `rangeflow ops [OP]`: every operator's ports and parameters, generated from the specs
/// (the only place parameters are documented, so this output is always current).
#include "engine/cli/cli.h"

#include "engine/errors.h"
#include "engine/params.h"

#include <ostream>

namespace rf::cli {

static const char* const kOpsHelp = R"(Usage: rangeflow ops [OP]

Lists every operator (or just OP): summary, input and output ports with their chunk kinds,
concurrency, and parameters with type, default (or "required"), unit, valid range and meaning.
)";

static void printOp(const OperatorEntry& e, std::ostream& out) {
    const OperatorSpec& s = e.spec;
    out << s.op << " — " << s.summary << "\n";
    auto ports = [&](const char* label, const std::vector<PortSpec>& list) {
        out << "  " << label << ": ";
        if (list.empty()) out << "(none)";
        for (std::size_t i = 0; i < list.size(); ++i)
            out << (i ? ", " : "") << list[i].name << " [" << list[i].kind << "]";
        out << "\n";
    };
    ports("inputs ", s.inputs);
    ports("outputs", s.outputs);
    out << "  runs:    "
        << (e.makeSource ? std::string_view("source") : concurrencyName(s.concurrency))
        << (s.gather == Gather::BySubstreamName
                ? ", after all upstream work: one stream per sub-stream name, gathered over all "
                  "input streams"
            : s.gather == Gather::All ? ", after all upstream work: all input streams as one"
                                      : "")
        << "\n";
    if (s.params.empty()) out << "  params:  (none)\n";
    for (const auto& p : s.params) {
        out << "  " << p.name << " (" << paramTypeName(p.type);
        if (!p.unit.empty()) out << ", " << p.unit;
        out << ") = " << (p.defaultValue ? formatParamValue(*p.defaultValue) : "required");
        if (p.min || p.max) {
            out << "  range ";
            out << (p.min ? formatParamValue(*p.min) : "-inf") << ".."
                << (p.max ? formatParamValue(*p.max) : "inf");
        }
        if (!p.choices.empty()) {
            out << "  one of ";
            for (std::size_t i = 0; i < p.choices.size(); ++i) out << (i ? "|" : "") << p.choices[i];
        }
        out << "\n      " << p.doc << "\n";
    }
}

int opsCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
    for (const auto& a : args)
        if (a == "-h" || a == "--help") {
            out << kOpsHelp;
            return kExitOk;
        }
    if (args.size() > 1) throw UsageError("ops takes at most one OP name");
    if (args.size() == 1) {
        const OperatorEntry* e = registry().find(args[0]);
        if (!e) {
            std::string known;
            for (const auto* k : registry().entries()) known += (known.empty() ? "" : ", ") + std::string(k->spec.op);
            throw UsageError("unknown operator '" + args[0] + "' (known: " + known + ")");
        }
        printOp(*e, out);
        return kExitOk;
    }
    bool first = true;
    for (const auto* e : registry().entries()) {
        if (!first) out << "\n";
        first = false;
        printOp(*e, out);
    }
    return kExitOk;
}

} // namespace rf::cli
