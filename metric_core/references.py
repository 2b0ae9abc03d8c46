"""The bibliography: every work that the code and the documentation cite, once.

How to cite. Name a work by its key in square brackets, ``[Rushmeier1995]``, and give the place
inline where a formula is coded: ``# eq. (4) of [Rushmeier1995]``, ``[Daly1993, Sect. 3]``. A
module's docstring ends with a ``References`` section that lists the keys it cites; the full
entries live here, and ``docs/references.md`` is made from them (``python -m
metric_core.references > docs/references.md``). ``tests/test_references.py`` checks that every
key cited in the code and the docs is here, that every entry here is cited, and that the
Markdown is current. A key is the first author's family name and the year, with a word after the
year where one author has two works in a year (``[Jakob2022Mitsuba]``, ``[Jakob2022DrJit]``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: What a key looks like where it is cited: ``[Daly1993]``, ``[Jakob2022DrJit]``.
KEY_PATTERN = re.compile(r"\[([A-Z][A-Za-z]*[0-9]{4}[A-Za-z]*)[],]")


@dataclass(frozen=True)
class Reference:
    """One work: its key, the citation (authors, year, title, where), and a DOI or address."""

    key: str
    citation: str
    doi: str | None = None
    url: str | None = None

    @property
    def link(self) -> str | None:
        return f"https://doi.org/{self.doi}" if self.doi else self.url

    def __str__(self) -> str:
        return f"{self.citation} {self.link}" if self.link else self.citation


REFERENCES: dict[str, Reference] = {
    r.key: r
    for r in (
        Reference(
            "Afra2024",
            "Áfra, A. T. (2024). Intel Open Image Denoise, version 2.",
            url="https://www.openimagedenoise.org",
        ),
        Reference(
            "Andersson2020",
            "Andersson, P., Nilsson, J., Akenine-Möller, T., Oskarsson, M., Åström, K. & "
            "Fairchild, M. D. (2020). FLIP: a difference evaluator for alternating images. "
            "*Proceedings of the ACM on Computer Graphics and Interactive Techniques* 3(2), 15.",
            doi="10.1145/3406183",
        ),
        Reference(
            "Andersson2021",
            "Andersson, P., Nilsson, J., Shirley, P. & Akenine-Möller, T. (2021). Visualizing "
            "errors in rendered high dynamic range images. *Eurographics 2021 Short Papers*.",
            doi="10.2312/egs.20211015",
        ),
        Reference(
            "Ashraf2024",
            "Ashraf, M., Mantiuk, R. K., Chapiro, A. & Wuerger, S. (2024). castleCSF: a "
            "contrast sensitivity function of color, area, spatiotemporal frequency, luminance "
            "and eccentricity. *Journal of Vision* 24(4), 5.",
            doi="10.1167/jov.24.4.5",
        ),
        Reference(
            "Boll1979",
            "Boll, S. F. (1979). Suppression of acoustic noise in speech using spectral "
            "subtraction. *IEEE Transactions on Acoustics, Speech, and Signal Processing* "
            "27(2), 113-120.",
            doi="10.1109/TASSP.1979.1163209",
        ),
        Reference(
            "BurtAdelson1983",
            "Burt, P. J. & Adelson, E. H. (1983). The Laplacian pyramid as a compact image "
            "code. *IEEE Transactions on Communications* 31(4), 532-540.",
            doi="10.1109/TCOM.1983.1095851",
        ),
        Reference(
            "CIE2006",
            "CIE 170-1:2006. Fundamental chromaticity diagram with physiological axes, part 1. "
            "Commission Internationale de l'Eclairage, Vienna.",
        ),
        Reference(
            "Campbell1966",
            "Campbell, F. W., Kulikowski, J. J. & Levinson, J. (1966). The effect of "
            "orientation on the visual resolution of gratings. *Journal of Physiology* 187, "
            "427-436.",
        ),
        Reference(
            "Cohen1988",
            "Cohen, M. F., Chen, S. E., Wallace, J. R. & Greenberg, D. P. (1988). A progressive "
            "refinement approach to fast radiosity image generation. *Computer Graphics (Proc. "
            "SIGGRAPH '88)* 22(4), 75-84.",
            doi="10.1145/54852.378487",
        ),
        Reference(
            "Daly1993",
            "Daly, S. (1993). The visible differences predictor: an algorithm for the "
            "assessment of image fidelity. In A. B. Watson (ed.), *Digital Images and Human "
            "Vision*, pp. 179-206. MIT Press, Cambridge, MA.",
        ),
        Reference(
            "Dammertz2010",
            "Dammertz, H., Hanika, J., Keller, A. & Lensch, H. P. A. (2010). A hierarchical "
            "automatic stopping condition for Monte Carlo global illumination. In *Proc. WSCG "
            "2010 (Full Papers)*, pp. 159-164.",
        ),
        Reference(
            "Derrington1984",
            "Derrington, A. M., Krauskopf, J. & Lennie, P. (1984). Chromatic mechanisms in "
            "lateral geniculate nucleus of macaque. *Journal of Physiology* 357, 241-265.",
            doi="10.1113/jphysiol.1984.sp015499",
        ),
        Reference(
            "Firmino2022",
            "Firmino, A., Frisvad, J. R. & Jensen, H. W. (2022). Progressive denoising of Monte "
            "Carlo rendered images. *Computer Graphics Forum* 41(2) (Eurographics 2022), 1-11.",
            doi="10.1111/cgf.14454",
        ),
        Reference(
            "Gervais1984",
            "Gervais, M. J., Harvey, L. O. & Roberts, J. O. (1984). Identification confusions "
            "among letters of the alphabet. *Journal of Experimental Psychology: Human "
            "Perception and Performance* 10(5), 655-666.",
        ),
        Reference(
            "ITU2015",
            "ITU-R Recommendation BT.709-6 (2015). Parameter values for the HDTV standards for "
            "production and international programme exchange. International "
            "Telecommunication Union, Geneva.",
        ),
        Reference(
            "Jakob2022DrJit",
            "Jakob, W., Speierer, S., Roussel, N. & Vicini, D. (2022). Dr.Jit: a just-in-time "
            "compiler for differentiable rendering. *ACM Transactions on Graphics* 41(4), 124.",
            doi="10.1145/3528223.3530099",
        ),
        Reference(
            "Jakob2022Mitsuba",
            "Jakob, W., Speierer, S., Roussel, N., Nimier-David, M., Vicini, D., Zeltner, T., "
            "Nicolet, B., Crespo, M., Leroy, V. & Zhang, Z. (2022). Mitsuba 3 renderer, "
            "version 3.",
            url="https://mitsuba-renderer.org",
        ),
        Reference(
            "MannosSakrison1974",
            "Mannos, J. L. & Sakrison, D. J. (1974). The effects of a visual fidelity "
            "criterion on the encoding of images. *IEEE Transactions on Information Theory* "
            "20(4), 525-536.",
        ),
        Reference(
            "Mantiuk2021",
            "Mantiuk, R. K., Denes, G., Chapiro, A., Kaplanyan, A., Rufo, G., Bachy, R., "
            "Lian, T. & Patney, A. (2021). FovVideoVDP: a visible difference predictor for wide "
            "field-of-view video. *ACM Transactions on Graphics* 40(4), 49.",
            doi="10.1145/3450626.3459831",
        ),
        Reference(
            "Mantiuk2024",
            "Mantiuk, R. K., Hanji, P., Ashraf, M., Asano, Y. & Chapiro, A. (2024). "
            "ColorVideoVDP: a visual difference predictor for image, video and display "
            "distortions. *ACM Transactions on Graphics* 43(4), 129.",
            doi="10.1145/3658144",
        ),
        Reference(
            "Muller2017",
            "Müller, T. (2017). tev: the EDR viewer (its IPC protocol: src/Ipc.cpp and "
            "include/tev/Ipc.h).",
            url="https://github.com/Tom94/tev",
        ),
        Reference(
            "Ramani2008",
            "Ramani, S., Blu, T. & Unser, M. (2008). Monte-Carlo SURE: a black-box "
            "optimization of regularization parameters for general denoising algorithms. "
            "*IEEE Transactions on Image Processing* 17(9), 1540-1554.",
            doi="10.1109/TIP.2008.2001404",
        ),
        Reference(
            "Rushmeier1995",
            "Rushmeier, H., Ward, G., Piatko, C., Sanders, P. & Rust, B. (1995). Comparing "
            "real and synthetic images: some ideas about metrics. In *Rendering Techniques '95* "
            "(Proc. 6th Eurographics Rendering Workshop, Dublin), pp. 82-91. Springer, "
            "Vienna.",
            doi="10.1007/978-3-7091-9430-0_9",
        ),
        Reference(
            "Steele2014",
            "Steele, G. L., Lea, D. & Flood, C. H. (2014). Fast splittable pseudorandom number "
            "generators. In *Proc. OOPSLA 2014*, pp. 453-472. ACM.",
        ),
        Reference(
            "Stein1981",
            "Stein, C. M. (1981). Estimation of the mean of a multivariate normal "
            "distribution. *The Annals of Statistics* 9(6), 1135-1151.",
            doi="10.1214/aos/1176345632",
        ),
        Reference(
            "Zirr2018",
            "Zirr, T., Hanika, J. & Dachsbacher, C. (2018). Re-weighting firefly samples for "
            "improved finite-sample Monte Carlo estimates. *Computer Graphics Forum* 37(6), "
            "410-421.",
            doi="10.1111/cgf.13335",
        ),
    )
}


def cited_keys(text: str) -> set[str]:
    """Every ``[Key1999]`` cited in ``text``."""
    return set(KEY_PATTERN.findall(text))


def markdown() -> str:
    """The bibliography as ``docs/references.md``."""
    lines = [
        "# References",
        "",
        "Every work the code and these documents cite. The code cites a work by its key, "
        "`[Rushmeier1995]`; the entries are kept in `metric_core/references.py`, from which "
        "this page is made (`python -m metric_core.references > docs/references.md`).",
        "",
    ]
    for ref in sorted(REFERENCES.values(), key=lambda r: r.key.lower()):
        link = f" <{ref.link}>" if ref.link else ""
        lines.append(f"- **[{ref.key}]** {ref.citation}{link}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
