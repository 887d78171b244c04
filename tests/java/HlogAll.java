// For tests/tests/java_hlog.rs: runs the Java HdrHistogram's own HistogramLogProcessor on many
// interval logs in one JVM. Each line of the list file (the only argument) is
// "<input .hlog>\t<output prefix>"; for each, the processor is run as
// `HistogramLogProcessor -i <input> -o <prefix> -outputValueUnitRatio 1`, which writes
// <prefix> (the intervals) and <prefix>.hgrm (the percentile distribution of the whole log).
// A processor that throws is reported on stderr with its input and the run goes on; the test
// then finds its output missing or empty.
import java.nio.file.Files;
import java.nio.file.Paths;
import java.util.List;
import org.HdrHistogram.HistogramLogProcessor;

public class HlogAll {
    public static void main(String[] args) throws Exception {
        List<String> lines = Files.readAllLines(Paths.get(args[0]));
        int failed = 0;
        for (String line : lines) {
            if (line.isEmpty()) continue;
            String[] f = line.split("\t");
            try {
                new HistogramLogProcessor(new String[] {
                    "-i", f[0], "-o", f[1], "-outputValueUnitRatio", "1"
                }).run();
            } catch (Throwable t) {
                failed++;
                System.err.println("HlogAll: " + f[0] + ": " + t);
            }
        }
        System.err.println("HlogAll: " + lines.size() + " logs, " + failed + " threw");
    }
}
